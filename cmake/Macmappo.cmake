# Shared build settings for macmappo targets.

# Applies warnings (and -Werror when MACMAPPO_WERROR is on) to one of our own targets.
function(macmappo_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(MACMAPPO_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# Declares a library `macmappo_<name>` with alias `macmappo::<name>` from hand-listed sources.
function(macmappo_add_library name)
  add_library(macmappo_${name} ${ARGN})
  add_library(macmappo::${name} ALIAS macmappo_${name})
  target_include_directories(macmappo_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  macmappo_target_defaults(macmappo_${name})
endfunction()

# Declares a GoogleTest binary and registers its tests with CTest.
#   macmappo_add_test(NAME SOURCES a.cc ... LIBS x y ... [LABELS l ...])
function(macmappo_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  macmappo_target_defaults(${name})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    MACMAPPO_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
    MACMAPPO_CLI_PATH="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/macmappo")
  set(props "")
  if(T_LABELS)
    set(props PROPERTIES LABELS "${T_LABELS}")
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 ${props})
endfunction()
