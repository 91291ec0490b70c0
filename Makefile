# The README's two commands are `make demo` and `make test`; both set everything up by themselves
# (scripts/bootstrap.sh: pinned .venv + colcon build, idempotent).
.PHONY: demo full test test-core build bench clean sample docs

demo:            ## the main job: paper Table 2 scenarios through the ROS graph, recorded + analysed
	scripts/run.sh reproduce

full:            ## make demo with the Figure 2 and 3 sweeps flown through the ROS graph too
	scripts/run.sh reproduce --full

test:            ## the whole test suite
	scripts/run.sh python -m pytest test

test-core:       ## only the ROS-free core tests
	scripts/run.sh python -m pytest test/core

build:
	scripts/bootstrap.sh

bench:           ## speed figures beside their targets (printed, not asserted; bench/bench_all.py)
	scripts/run.sh python bench/bench_all.py

docs:            ## the documentation site: build/docs/html/index.html (warnings and broken links fail)
	scripts/run.sh python scripts/build_docs.py

clean:
	rm -rf build install log

sample:          ## re-record bags/sample (paper configuration, step, disturbance 0.1, 20 s)
	scripts/run.sh python -m quad_mpc.tools.reproduce.sample bags/sample
