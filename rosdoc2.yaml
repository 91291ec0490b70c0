## rosdoc2 settings: the package's own Sphinx project is in docs/ (conf.py), the directory
## `make docs` builds.
type: 'rosdoc2 config'
version: 1
---
settings:
  generate_package_index: false
  always_run_doxygen: false
  always_run_sphinx_apidoc: false
builders:
  - sphinx:
      name: 'quad_mpc'
      sphinx_sourcedir: 'docs/'
      output_dir: ''
