from quad_mpc.tools.campaign import main

raise SystemExit(main())
