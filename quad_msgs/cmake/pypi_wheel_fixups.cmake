# Work-around for the ROS 2 Jazzy PyPI wheels (contained in this package's build).
#
# Why: the message wheels (std_msgs, builtin_interfaces, geometry_msgs, ...) were built in a
# manylinux container, and their exported CMake target
# <pkg>::<pkg>__rosidl_generator_py lists that container's include directories
#   /opt/python/cp311-cp311/include/python3.11
#   /opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include
# in INTERFACE_INCLUDE_DIRECTORIES. Those paths do not exist on this machine, and CMake refuses
# an imported target with a non-existent include directory, so any interface package that depends
# on them fails to configure.
#
# What: after the dependencies are found, rewrite those entries -- in this CMake run only, never in
# the installed files -- to the include directories of the Python interpreter and numpy that
# actually build this package. Targets whose include directories all exist (a regular ROS install
# from apt or source) are left untouched, so this is a no-op there.

function(quad_msgs_fix_wheel_exports)
  get_directory_property(_targets IMPORTED_TARGETS)
  set(_bad_prefix "/opt/python/cp311-cp311")
  set(_needs_fix FALSE)
  foreach(_t IN LISTS _targets)
    get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(_inc AND "${_inc}" MATCHES "${_bad_prefix}")
      set(_needs_fix TRUE)
    endif()
  endforeach()
  if(NOT _needs_fix)
    return()
  endif()

  find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
  execute_process(
    COMMAND "${Python3_EXECUTABLE}" -c "import numpy; print(numpy.get_include())"
    OUTPUT_VARIABLE _numpy_inc OUTPUT_STRIP_TRAILING_WHITESPACE
    RESULT_VARIABLE _rc)
  if(NOT _rc EQUAL 0 OR NOT EXISTS "${_numpy_inc}")
    message(FATAL_ERROR "quad_msgs: numpy is needed to build the Python bindings "
                        "(${Python3_EXECUTABLE} -c 'import numpy' failed)")
  endif()

  foreach(_t IN LISTS _targets)
    get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _inc OR NOT "${_inc}" MATCHES "${_bad_prefix}")
      continue()
    endif()
    set(_fixed "")
    foreach(_dir IN LISTS _inc)
      if(_dir MATCHES "^${_bad_prefix}/include/python")
        list(APPEND _fixed ${Python3_INCLUDE_DIRS})
      elseif(_dir MATCHES "^${_bad_prefix}/.*numpy")
        list(APPEND _fixed "${_numpy_inc}")
      elseif(_dir MATCHES "^${_bad_prefix}")
        message(WARNING "quad_msgs: dropping unknown wheel include dir ${_dir} from ${_t}")
      else()
        list(APPEND _fixed "${_dir}")
      endif()
    endforeach()
    list(REMOVE_DUPLICATES _fixed)
    set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
    message(STATUS "quad_msgs: fixed PyPI-wheel include dirs of ${_t}")
  endforeach()
endfunction()
