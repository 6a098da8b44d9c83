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
#   macmappo_add_test(NAME SOURCES a.cc ... LIBS x y ... [LABELS l ...] [TIMEOUT s])
# Every test gets a ctest TIMEOUT: TIMEOUT when given, else by label (runtime and slurm: 600 s,
# torch and cli: 300 s, none: 60 s unit tests), so one hang can never use up a CI run.
function(macmappo_add_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  macmappo_target_defaults(${name})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    MACMAPPO_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
    MACMAPPO_CLI_PATH="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/macmappo")
  set(timeout 60)
  if("runtime" IN_LIST T_LABELS OR "slurm" IN_LIST T_LABELS)
    set(timeout 600)
  elseif("torch" IN_LIST T_LABELS OR "cli" IN_LIST T_LABELS)
    set(timeout 300)
  endif()
  if(T_TIMEOUT)
    set(timeout ${T_TIMEOUT})
  endif()
  set(props PROPERTIES TIMEOUT ${timeout})
  if(T_LABELS)
    list(APPEND props LABELS "${T_LABELS}")
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 ${props})
endfunction()
