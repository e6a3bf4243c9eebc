# Optional CMake build of the controller FMU's shared library (build_fmu.py needs no CMake and
# also zips the FMU). Usage:
#   cmake -S controller_fmu_src -B build/controller && cmake --build build/controller
#   (then `cmake --build build/controller --target fmu` zips fmus/ThrowController.fmu via build_fmu.py)
cmake_minimum_required(VERSION 3.16)
project(ThrowController LANGUAGES C)

find_package(Python3 COMPONENTS Interpreter REQUIRED)
if(NOT FMI_HEADERS_DIR)
  execute_process(
    COMMAND ${Python3_EXECUTABLE} -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))"
    OUTPUT_VARIABLE FMI_HEADERS_DIR OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _fmpy_rc)
  if(NOT _fmpy_rc EQUAL 0)
    message(FATAL_ERROR "fmpy not found: install it or pass -DFMI_HEADERS_DIR=<folder with fmi2Functions.h>")
  endif()
endif()

add_library(ThrowController SHARED model.c planner.c control.c predictor.c fmi2Functions.c)
target_include_directories(ThrowController PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${FMI_HEADERS_DIR})
set_target_properties(ThrowController PROPERTIES PREFIX "" C_STANDARD 99 C_STANDARD_REQUIRED ON
                      C_EXTENSIONS OFF C_VISIBILITY_PRESET hidden POSITION_INDEPENDENT_CODE ON)
target_compile_definitions(ThrowController PRIVATE _POSIX_C_SOURCE=200112L)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(ThrowController PRIVATE -Wall -Wextra -Wpedantic -Werror)
  target_link_libraries(ThrowController PRIVATE m)
endif()

add_custom_target(fmu
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/build_fmu.py
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/..
  COMMENT "zipping fmus/ThrowController.fmu")
