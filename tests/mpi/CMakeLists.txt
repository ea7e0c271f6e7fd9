# The MPI tests (KMPS_ENABLE_MPI): one GoogleTest program run on 1 to 4 ranks, and the refusal of a rank count a case
# cannot use. Label `mpi`; each run alone (they oversubscribe the cores), one OpenMP thread a rank.
find_package(GTest REQUIRED)

add_executable(kmps_mpi_tests main.cpp test_decomposition.cpp test_frames.cpp test_particles.cpp test_ppe.cpp test_step.cpp)
target_link_libraries(kmps_mpi_tests PRIVATE kmps_mpi GTest::gtest)
target_compile_definitions(kmps_mpi_tests PRIVATE KMPS_CASES_DIR="${PROJECT_SOURCE_DIR}/cases"
                                                  KMPS_MPI_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
target_compile_options(kmps_mpi_tests PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)

add_executable(kmps_mpi_decompose decompose.cpp)
target_link_libraries(kmps_mpi_decompose PRIVATE kmps_mpi)
target_compile_options(kmps_mpi_decompose PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)

# Open MPI wants --oversubscribe to start more ranks than cores, and --allow-run-as-root in containers run as root.
execute_process(COMMAND ${MPIEXEC_EXECUTABLE} --version OUTPUT_VARIABLE _mpiexec_version ERROR_QUIET)
set(_flags "")
if(_mpiexec_version MATCHES "Open MPI|OpenRTE")
  set(_flags --oversubscribe --allow-run-as-root)
endif()
set(KMPS_MPIEXEC_EXTRA_FLAGS "" CACHE STRING "More flags for ${MPIEXEC_EXECUTABLE} in the MPI tests")
set(mpirun ${MPIEXEC_EXECUTABLE} ${_flags} ${KMPS_MPIEXEC_EXTRA_FLAGS} ${MPIEXEC_PREFLAGS})

set(env "OMP_NUM_THREADS=1;OMP_PROC_BIND=false")
foreach(np 1 2 3 4)
  add_test(NAME mpi_np${np} COMMAND ${mpirun} ${MPIEXEC_NUMPROC_FLAG} ${np} $<TARGET_FILE:kmps_mpi_tests>)
  set_tests_properties(mpi_np${np} PROPERTIES LABELS mpi RUN_SERIAL TRUE TIMEOUT 900 ENVIRONMENT "${env}")
endforeach()
# The narrow tank spans 3 x 1 cells: 4 ranks are refused (message, non-zero exit), 3 are placed.
set(narrow ${CMAKE_CURRENT_SOURCE_DIR}/data/narrow_2d.toml)
add_test(NAME mpi_refuse_np4
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/refuse.sh ${CMAKE_CURRENT_BINARY_DIR}/refuse_np4.log
                 ${mpirun} ${MPIEXEC_NUMPROC_FLAG} 4 $<TARGET_FILE:kmps_mpi_decompose> ${narrow})
add_test(NAME mpi_decompose_np3
         COMMAND ${mpirun} ${MPIEXEC_NUMPROC_FLAG} 3 $<TARGET_FILE:kmps_mpi_decompose> ${narrow})
set_tests_properties(mpi_decompose_np3 PROPERTIES PASS_REGULAR_EXPRESSION "3 ranks as 3 x 1 blocks of a 3 x 1 cell grid")
set_tests_properties(mpi_refuse_np4 mpi_decompose_np3 PROPERTIES LABELS mpi RUN_SERIAL TRUE TIMEOUT 120
                                                                  ENVIRONMENT "${env}")
# `mpirun -np N kmps run`: the same series as one rank, a restart on another rank count, the refusals.
add_test(NAME mpi_run_ranks
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_ranks.sh $<TARGET_FILE:kmps_cli> ${PROJECT_SOURCE_DIR}/cases
                 ${CMAKE_CURRENT_BINARY_DIR}/run_ranks ${mpirun} ${MPIEXEC_NUMPROC_FLAG})
set_tests_properties(mpi_run_ranks PROPERTIES LABELS mpi RUN_SERIAL TRUE TIMEOUT 600 ENVIRONMENT "${env}")
