# The compiled core, mobman_pin._core (nanobind), built by scikit-build-core
# when `pip install .` runs (pyproject.toml). Pinocchio is used header-only:
# its headers come from the `libpinocchio` wheel, Boost's from `cmeel-boost`,
# Eigen's from `cmeel-eigen` and proxsuite's (the torque QP, header-only) from
# `proxsuite`, all build requirements; nothing is linked,
# so the core does not depend on the ABI of the Pinocchio that runs it. If
# anything here fails, pyproject.toml's override installs the pure-Python
# package instead.
cmake_minimum_required(VERSION 3.18...3.31)
project(mobman_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

# The cmeel wheels' include folders, wherever the build environment put them.
execute_process(
  COMMAND "${Python_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/cpp/find_headers.py"
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE MOBMAN_HEADER_DIRS
  RESULT_VARIABLE MOBMAN_HEADERS_FOUND)
if(NOT MOBMAN_HEADERS_FOUND EQUAL 0)
  message(FATAL_ERROR "Pinocchio, Boost, Eigen or proxsuite headers not found: ${MOBMAN_HEADER_DIRS}")
endif()
message(STATUS "mobman_pin core headers: ${MOBMAN_HEADER_DIRS}")

# What the compiled core was built from, so a source checkout can tell a stale core.
file(GLOB MOBMAN_CORE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/*.hpp" "${CMAKE_CURRENT_SOURCE_DIR}/cpp/*.cpp")
list(SORT MOBMAN_CORE_SOURCES)
set(MOBMAN_DIGEST_TEXT "")
foreach(source IN LISTS MOBMAN_CORE_SOURCES)
  file(SHA256 "${source}" hash)
  get_filename_component(name "${source}" NAME)
  string(APPEND MOBMAN_DIGEST_TEXT "${name} ${hash}\n")
endforeach()
string(SHA256 MOBMAN_SOURCE_DIGEST "${MOBMAN_DIGEST_TEXT}")
# an edited source re-runs this configure step, so the digest follows the sources
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${MOBMAN_CORE_SOURCES})

# Pinocchio's one translation unit, apart, so that it compiles beside the others.
add_library(mobman_robot OBJECT cpp/robot.cpp)
set_target_properties(mobman_robot PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(mobman_robot SYSTEM PRIVATE ${MOBMAN_HEADER_DIRS})
target_compile_definitions(mobman_robot PRIVATE
  BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS BOOST_MPL_LIMIT_LIST_SIZE=30
  BOOST_MPL_LIMIT_VECTOR_SIZE=30 BOOST_FUSION_INVOKE_MAX_ARITY=12)

# NOMINSIZE: nanobind would compile the module's own sources with -Os, the
# closed loop (control.cpp, simulation.cpp) included; they take -O3 like robot.cpp.
nanobind_add_module(_core NB_STATIC NOMINSIZE
  cpp/bindings.cpp cpp/control.cpp cpp/laws.cpp cpp/qp.cpp cpp/simulation.cpp $<TARGET_OBJECTS:mobman_robot>)
target_include_directories(_core SYSTEM PRIVATE ${MOBMAN_HEADER_DIRS})
target_compile_definitions(_core PRIVATE MOBMAN_SOURCE_DIGEST="${MOBMAN_SOURCE_DIGEST}")
# the package's own sources compile without warnings (the headers of Pinocchio,
# Eigen and Boost are SYSTEM includes, nanobind's are its own)
target_compile_options(_core PRIVATE -Wall -Wextra)
target_compile_options(mobman_robot PRIVATE -Wall -Wextra)
# link-time optimization lets the loop inline the Robot calls (5 % of a step here)
include(CheckIPOSupported)
check_ipo_supported(RESULT MOBMAN_IPO OUTPUT MOBMAN_IPO_WHY)
if(MOBMAN_IPO)
  set_property(TARGET _core mobman_robot PROPERTY INTERPROCEDURAL_OPTIMIZATION ON)
endif()
install(TARGETS _core LIBRARY DESTINATION mobman_pin)
