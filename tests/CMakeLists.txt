flashmat_add_test(base ${CMAKE_CURRENT_SOURCE_DIR}/base flashmat::base)
flashmat_add_test(photo ${CMAKE_CURRENT_SOURCE_DIR}/photo flashmat::photo)
flashmat_add_test(export ${CMAKE_CURRENT_SOURCE_DIR}/export flashmat::export)
flashmat_add_test(maps ${CMAKE_CURRENT_SOURCE_DIR}/maps TORCH flashmat::maps)
flashmat_add_test(render ${CMAKE_CURRENT_SOURCE_DIR}/render TORCH flashmat::render)
flashmat_add_test(synth ${CMAKE_CURRENT_SOURCE_DIR}/synth TORCH flashmat::synth)
flashmat_add_test(nn ${CMAKE_CURRENT_SOURCE_DIR}/nn TORCH flashmat::core)
if(FLASHMAT_BUILD_SERVICE AND TARGET flashmat_service)
  flashmat_add_test(service ${CMAKE_CURRENT_SOURCE_DIR}/service flashmat_service flashmat_proto
                    flashmat_client)
  # Test support that is not a *_test.cpp: a throwaway PostgreSQL cluster, and fresh stores of
  # each kind for the shared store suite.
  target_sources(test_service PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/service/pg_cluster.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/service/store_backends.cpp)
  # The API's tests again with every in-process server on PostgreSQL (a throwaway cluster the
  # tests start; test_support.h). Left out: what is about SQLite itself (its quota, its fault
  # triggers), the stores' own suites (they run on both already) and the browser and Blender
  # tests, which do not touch the store beyond the API's paths tested here.
  add_test(NAME service_postgres COMMAND test_service --gtest_brief=1
           --gtest_filter=CaptureApi.*:FailedCapture.*:Queue.*:Auth.*:Cors.*:BadInput.*:Contract.*:Cli.*:DecodeBudget.*:NginxFront.*)
  set_tests_properties(service_postgres PROPERTIES ENVIRONMENT FLASHMAT_TEST_STORE=postgresql
                       TIMEOUT 900)
  # slow_client_test.cpp checks the server's private eviction policy (connection_guard.h).
  target_include_directories(test_service PRIVATE ${PROJECT_SOURCE_DIR}/server/src)
endif()
# tests/synth runs the flashmat-synth tool end to end.
if(TARGET test_synth AND TARGET flashmat-synth)
  add_dependencies(test_synth flashmat-synth)
endif()
# tests/nn runs the flashmat-train tool end to end.
if(TARGET test_nn AND TARGET flashmat-train)
  add_dependencies(test_nn flashmat-train)
endif()
