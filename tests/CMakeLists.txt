find_package(GTest REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

add_executable(kmps_tests
  main.cpp
  test_weight.cpp
  test_neighbors.cpp
  test_operators.cpp
  test_ppe.cpp
  test_runs.cpp
  test_cli.cpp)
target_link_libraries(kmps_tests PRIVATE kmps GTest::gtest Eigen3::Eigen)
target_compile_definitions(kmps_tests PRIVATE KMPS_CASES_DIR="${PROJECT_SOURCE_DIR}/cases"
                                              KMPS_EXE="$<TARGET_FILE:kmps_cli>")
target_compile_options(kmps_tests PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)

# Each backend is its own ctest entry; OpenMP runs at 1 and 2 threads. Host-only tests (no backend in the name)
# run once.
set(backends Serial)
if(Kokkos_ENABLE_OPENMP)
  list(APPEND backends OpenMP)
endif()
if(Kokkos_ENABLE_CUDA)
  list(APPEND backends Cuda)
endif()
add_test(NAME host COMMAND kmps_tests --gtest_filter=-*/Serial.*:*/OpenMP.*:*/Cuda.*)
set_tests_properties(host PROPERTIES ENVIRONMENT OMP_NUM_THREADS=1)
foreach(backend IN LISTS backends)
  if(backend STREQUAL "OpenMP")
    foreach(threads 1 2)
      add_test(NAME openmp_${threads}thread COMMAND kmps_tests --gtest_filter=*/OpenMP.*)
      set_tests_properties(openmp_${threads}thread PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=${threads};OMP_PROC_BIND=false")
    endforeach()
  else()
    string(TOLOWER ${backend} name)
    add_test(NAME ${name} COMMAND kmps_tests --gtest_filter=*/${backend}.*)
  endif()
endforeach()
