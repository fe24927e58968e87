# The Python module `taut` (docs/python.md): pybind11 (Debian pybind11-dev) against the system
# interpreter /usr/bin/python3 with its development files (python3-dev) and numpy
# (python3-numpy). Built whenever all three are found; otherwise configuring says what is
# missing and the `python` test reports why it did not run.
#
# Layout: build/python/taut/ is the package (__init__.py, its .pyi stub, py.typed and the
# compiled _taut module), so `PYTHONPATH=build/python /usr/bin/python3 -c "import taut"` works
# after a build; `cmake --install` copies the same folder to TAUT_PYTHON_INSTALL_DIR.
set(TAUT_PYTHON "/usr/bin/python3" CACHE FILEPATH "the Python interpreter the module is built for")
set(Python3_EXECUTABLE ${TAUT_PYTHON})
find_package(Python3 COMPONENTS Interpreter Development.Module NumPy)
set(TAUT_PYTHON_MISSING "")
if(NOT Python3_Interpreter_FOUND OR NOT Python3_Development.Module_FOUND)
  string(APPEND TAUT_PYTHON_MISSING " Python 3 development files (python3-dev) for ${TAUT_PYTHON};")
endif()
if(NOT Python3_NumPy_FOUND)
  string(APPEND TAUT_PYTHON_MISSING " numpy (python3-numpy);")
endif()
# pybind11's package looks for Python's development files itself (and fails without them).
if(Python3_Interpreter_FOUND AND Python3_Development.Module_FOUND)
  find_package(pybind11 2.6 CONFIG QUIET)
  if(NOT pybind11_FOUND)
    string(APPEND TAUT_PYTHON_MISSING " pybind11 (pybind11-dev);")
  endif()
endif()
if(TAUT_PYTHON_MISSING)
  message(STATUS "taut: the Python module is not built, missing:${TAUT_PYTHON_MISSING} scripts/install-deps.sh installs them")
  set(TAUT_PYTHON_MISSING "${TAUT_PYTHON_MISSING}" PARENT_SCOPE)
  return()
endif()

set(TAUT_PYTHON_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python/taut)
pybind11_add_module(taut_python MODULE src/module.cpp)
set_target_properties(taut_python PROPERTIES OUTPUT_NAME _taut LIBRARY_OUTPUT_DIRECTORY ${TAUT_PYTHON_PACKAGE_DIR})
target_link_libraries(taut_python PRIVATE taut::taut taut_warnings)

# The pure-Python half, copied beside the compiled module on every build that changes it.
set(py_files __init__.py __init__.pyi py.typed _sweep.py __main__.py)
set(py_outputs "")
foreach(f IN LISTS py_files)
  add_custom_command(OUTPUT ${TAUT_PYTHON_PACKAGE_DIR}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/taut/${f} ${TAUT_PYTHON_PACKAGE_DIR}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/taut/${f} VERBATIM)
  list(APPEND py_outputs ${TAUT_PYTHON_PACKAGE_DIR}/${f})
endforeach()
add_custom_target(taut_python_files ALL DEPENDS ${py_outputs})
add_dependencies(taut_python taut_python_files)

# Installed into the interpreter's own site folder under the prefix: Debian's python3 reads
# <prefix>/lib/python3.X/dist-packages for /usr/local (its posix_local scheme), elsewhere the
# standard lib/python3.X/site-packages. Relative, so the installed prefix stays relocatable.
execute_process(COMMAND ${Python3_EXECUTABLE} -c
  "import os, sysconfig; p = os.path.relpath(sysconfig.get_path('platlib', vars={'base': '/P', 'platbase': '/P'}), '/P'); print(p[len('local/'):] if p.startswith('local/') else p)"
  OUTPUT_VARIABLE TAUT_PYTHON_SITE OUTPUT_STRIP_TRAILING_WHITESPACE)
set(TAUT_PYTHON_INSTALL_DIR "${TAUT_PYTHON_SITE}" CACHE PATH
  "where `make install` puts the Python package taut, relative to the install prefix")
install(TARGETS taut_python LIBRARY DESTINATION ${TAUT_PYTHON_INSTALL_DIR}/taut)
install(FILES ${py_outputs} DESTINATION ${TAUT_PYTHON_INSTALL_DIR}/taut)
# `taut sweep` execs this interpreter on `-m taut sweep` (taut/__main__.py), found beside the executable (build tree:
# build/python) or under the prefix (bin/../TAUT_PYTHON_INSTALL_DIR): apps/cli/sweep_launch.cpp.
if(TARGET taut_cli)
  target_compile_definitions(taut_cli PRIVATE TAUT_PYTHON_EXE="${TAUT_PYTHON}"
                             TAUT_PYTHON_SITE="${TAUT_PYTHON_INSTALL_DIR}")
endif()
set(TAUT_PYTHON_BUILT ON PARENT_SCOPE)
