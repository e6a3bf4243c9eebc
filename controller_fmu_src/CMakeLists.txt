# Optional CMake build of the controller FMU's shared libraries (build_fmu.py needs no CMake and
# also zips the FMUs). Usage:
#   cmake -S controller_fmu_src -B build/controller && cmake --build build/controller
#   -> build/controller/fmi2/ThrowController.so (FMI 2.0) and build/controller/fmi3/ThrowController.so (FMI 3.0)
#   (then `cmake --build build/controller --target fmu` zips fmus/ThrowController.fmu and
#   fmus/ThrowController3.fmu via build_fmu.py)
# The variable table (variables.py) is turned into variables.h/variables.c and the model
# descriptions in the build folder (generated/), never in this folder.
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

set(GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_command(
  OUTPUT ${GEN_DIR}/variables.c ${GEN_DIR}/variables.h ${GEN_DIR}/modelDescription.xml ${GEN_DIR}/modelDescription3.xml
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/build_fmu.py --generate ${GEN_DIR}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/variables.py ${CMAKE_CURRENT_SOURCE_DIR}/codegen.py
          ${CMAKE_CURRENT_SOURCE_DIR}/../cosim/data/paper.toml
  COMMENT "generating variables.c/h and the model descriptions from variables.py")

set(MODEL_SOURCES model.c validate.c instance.c release.c plan_check.c plan_grid.c planner.c
    control.c predictor.c observer.c linalg.c adapt_setup.c lookahead.c observer_setup.c belt_bank.c
    ${GEN_DIR}/variables.c)
foreach(fmi 2 3)
  set(target ThrowController_fmi${fmi})
  add_library(${target} SHARED ${MODEL_SOURCES} fmi${fmi}Functions.c)
  target_include_directories(${target} PRIVATE ${GEN_DIR} ${CMAKE_CURRENT_SOURCE_DIR} ${FMI_HEADERS_DIR})
  set_target_properties(${target} PROPERTIES PREFIX "" OUTPUT_NAME ThrowController
                        LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fmi${fmi}
                        C_STANDARD 99 C_STANDARD_REQUIRED ON
                        C_EXTENSIONS OFF C_VISIBILITY_PRESET hidden POSITION_INDEPENDENT_CODE ON)
  target_compile_definitions(${target} PRIVATE _POSIX_C_SOURCE=200112L)
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror)
    target_link_libraries(${target} PRIVATE m)
  endif()
endforeach()

add_custom_target(fmu
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/build_fmu.py
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/..
  COMMENT "zipping fmus/ThrowController.fmu and fmus/ThrowController3.fmu")
