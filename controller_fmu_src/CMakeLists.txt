# Optional CMake build of the controller FMU's shared libraries (tools/build_fmu.py needs no CMake
# and also zips the FMUs). Usage:
#   cmake -S controller_fmu_src -B build/controller && cmake --build build/controller
#   -> build/controller/fmi2/ThrowController.so (FMI 2.0) and build/controller/fmi3/ThrowController.so (FMI 3.0)
#   (then `cmake --build build/controller --target fmu` zips fmus/ThrowController.fmu and
#   fmus/ThrowController3.fmu via tools/build_fmu.py)
# The variable table (variables.py) is turned into variables.h/variables.c and the model
# descriptions in the build folder (generated/), never in this folder. The list of sources is
# tools/build_fmu.py's (--list-sources: the .c files of the rooms, this folder, maths/ and fmi/),
# plus the generated variables.c and the shell of each FMI version; the include folders are the
# rooms.
cmake_minimum_required(VERSION 3.19)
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

set(SRC ${CMAKE_CURRENT_SOURCE_DIR})
set(GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_command(
  OUTPUT ${GEN_DIR}/variables.c ${GEN_DIR}/variables.h ${GEN_DIR}/modelDescription.xml ${GEN_DIR}/modelDescription3.xml
  COMMAND ${Python3_EXECUTABLE} ${SRC}/tools/build_fmu.py --generate ${GEN_DIR}
  DEPENDS ${SRC}/variables.py ${SRC}/tools/codegen.py ${SRC}/tools/build_fmu.py
  COMMENT "generating variables.c/h and the model descriptions from variables.py")

execute_process(
  COMMAND ${Python3_EXECUTABLE} ${SRC}/tools/build_fmu.py --list-sources
  OUTPUT_VARIABLE _sources OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
set(MODEL_SOURCES)
foreach(f ${_sources})
  list(APPEND MODEL_SOURCES ${SRC}/${f})
endforeach()
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${SRC}/tools/build_fmu.py)
foreach(fmi 2 3)
  set(target ThrowController_fmi${fmi})
  add_library(${target} SHARED ${MODEL_SOURCES} ${GEN_DIR}/variables.c ${SRC}/fmi/fmi${fmi}Functions.c)
  target_include_directories(${target} PRIVATE ${GEN_DIR} ${SRC} ${SRC}/maths ${SRC}/fmi ${FMI_HEADERS_DIR})
  set_target_properties(${target} PROPERTIES PREFIX "" OUTPUT_NAME ThrowController
                        LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fmi${fmi}
                        C_STANDARD 99 C_STANDARD_REQUIRED ON
                        C_EXTENSIONS OFF C_VISIBILITY_PRESET hidden POSITION_INDEPENDENT_CODE ON)
  target_compile_definitions(${target} PRIVATE _POSIX_C_SOURCE=200112L)
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror)
  endif()
  # libm (sin, cos, ...: buildDescription.xml declares it): NEEDED in the library, so a host
  # that has not loaded it itself (a C host's dlopen with RTLD_NOW) resolves every symbol;
  # THROW_LIBM_LINKED says so to maths/libm.h (direct calls, no dlopen at instantiation)
  if(NOT MSVC)
    target_link_libraries(${target} PRIVATE m)
    target_compile_definitions(${target} PRIVATE THROW_LIBM_LINKED)
  endif()
endforeach()

add_custom_target(fmu
  COMMAND ${Python3_EXECUTABLE} ${SRC}/tools/build_fmu.py
  WORKING_DIRECTORY ${SRC}/..
  COMMENT "zipping fmus/ThrowController.fmu and fmus/ThrowController3.fmu")
