find_package(GTest REQUIRED)
include(GoogleTest)

# Where the shared reference data lives (CI has it; tests skip with a message when it is absent).
# Override with the environment variable PHONENAV_DATA at run time.
get_filename_component(PHONENAV_DEFAULT_DATA "${CMAKE_SOURCE_DIR}/../shared/data" ABSOLUTE)

# Statistical studies over many seeded drives: label "slow"; everything else: "unit". Test preset `sanitize` runs
# the unit label under ASan + UBSan, `sanitize-full` (CI, .ci/run) both labels, the slow ones with
# PHONENAV_TEST_SCALE=0.2 (tests/test_util.hpp: fewer seeds / shorter drives, every code path).
set(PHONENAV_SLOW_TESTS test_filter_accuracy test_long_drive test_studies test_fast_vs_dense test_handling
    test_vehicle_dynamics test_events test_smoother test_field_equivariance)

# The navigator's units (src/nav/, private headers): their tests include them from src/.
set(PHONENAV_NAV_UNIT_TESTS test_initializer test_yaw_bank test_stationary_detector test_handling_detector
    test_gnss_policy)

# One executable per tests/test_*.cpp, so a test file stays independent of the others.
file(GLOB PHONENAV_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${PHONENAV_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE phonenav::phonenav GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  if(name IN_LIST PHONENAV_NAV_UNIT_TESTS)
    target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/src)
  endif()
  target_compile_options(${name} PRIVATE ${PHONENAV_WARNINGS})
  target_compile_definitions(${name} PRIVATE
    PHONENAV_DEFAULT_DATA="${PHONENAV_DEFAULT_DATA}"
    PHONENAV_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    PHONENAV_CLI_PATH="$<TARGET_FILE:phonenav_cli>")
  add_dependencies(${name} phonenav_cli)
  if(name IN_LIST PHONENAV_SLOW_TESTS)
    set(labels "slow")
  else()
    set(labels "unit")
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS ${labels})
endforeach()
add_test(NAME example_streaming COMMAND $<TARGET_FILE:example_streaming>)
set_tests_properties(example_streaming PROPERTIES LABELS unit)
