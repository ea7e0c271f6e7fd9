find_package(GTest REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

add_executable(kmps_tests
  main.cpp
  test_weight.cpp
  test_neighbors.cpp
  test_operators.cpp
  test_shifting.cpp
  test_ppe.cpp
  test_runs.cpp
  test_surface.cpp
  test_cli.cpp
  test_case.cpp)
target_link_libraries(kmps_tests PRIVATE kmps GTest::gtest Eigen3::Eigen)
target_compile_definitions(kmps_tests PRIVATE KMPS_CASES_DIR="${PROJECT_SOURCE_DIR}/cases"
                                              KMPS_MALFORMED_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data/malformed"
                                              KMPS_EXE="$<TARGET_FILE:kmps_cli>")
target_compile_options(kmps_tests PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)
# Eigen's AVX-512 conjugate gradient (the reference solver) trips GCC 12's -Wmaybe-uninitialized inside the
# compiler's own intrinsics header under -march=native: a false positive, in code that is not ours.
set_source_files_properties(test_ppe.cpp PROPERTIES COMPILE_OPTIONS $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)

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

# Validation and cross-backend comparison: whole runs of the kmps program (label `validation`).
find_program(KMPS_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT KMPS_PYTHON)
  find_program(KMPS_PYTHON NAMES python3 REQUIRED)
endif()
set(validation_out ${PROJECT_BINARY_DIR}/validation)
set(validate ${KMPS_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/validation/validate.py --kmps $<TARGET_FILE:kmps_cli>)
add_test(NAME validation_front
         COMMAND ${validate} front --out ${validation_out}/front --max-rms 0.06)
# (the stabilised preset with the mixed source, not in the paper: 5.2-6.9 at the floor and 2.4-2.8 at the wall under
# perturbations of the Courant number and the CG tolerance, HISTORY.md, The mixed source; the still-water preset:
# 4.7-5.5 and 2.2-3.3, README, The still-water preset since the twenty-sixth landing)
add_test(NAME validation_oscillation
         COMMAND ${validate} oscillation --out ${validation_out}/oscillation --min-ratio 1.25
                 --min-ratio-stabilised 1.8 --min-ratio-mixed 4.0 2.0 --min-ratio-still 4.0 2.0)
add_test(NAME validation_front_stabilised
         COMMAND ${validate} front --schemes stabilised --out ${validation_out}/front_stabilised --max-rms 0.045)
add_test(NAME validation_still_water
         COMMAND ${validate} stillwater --out ${validation_out}/still_water --min-gain 1.5 --max-bottom-sd 0.03
         --max-surface-early 0.02 --max-still 0.005 --max-still-bottom 0.005)
# the still-water preset in the 3D tank at 10 layers: at rest to 2 s (exact to roundoff)
add_test(NAME validation_still_water_3d
         COMMAND ${validate} stillwater3d --out ${validation_out}/still_water_3d --max-still 0.001 --max-growth 1.5)
# the still-water preset kicked with 1 mm/s RMS after its first step, to 2 s: at most 2 mm/s (0.95 measured; past
# 3.5 s it grows, README, Why it breaks out)
add_test(NAME validation_still_water_kicked
         COMMAND ${validate} kicked --schemes still --t-end 2 --max-kicked 0.002 --out ${validation_out}/kicked
                 --figures ${validation_out}/kicked)
add_test(NAME validation_hydrostatic_2d
         COMMAND ${validate} hydrostatic --out ${validation_out}/hydrostatic --max-error 0.02)
set_tests_properties(validation_front validation_oscillation validation_hydrostatic_2d validation_front_stabilised
                     validation_still_water validation_still_water_3d validation_still_water_kicked
                     PROPERTIES LABELS validation PROCESSORS 2)

set(cross ${CMAKE_CURRENT_SOURCE_DIR}/validation/cross_backend.sh $<TARGET_FILE:kmps_cli>)
if(Kokkos_ENABLE_OPENMP)
  add_test(NAME cross_backend_10_steps COMMAND ${cross} ${validation_out}/cross_steps steps serial 1 openmp 2 1e-10)
  add_test(NAME cross_backend_front COMMAND ${cross} ${validation_out}/cross_front front serial 1 openmp 2 0.01 0.3)
  # the still-water preset's own passes (dry walls, surface pressure, compatible source, the water's reference
  # density: a reduction over the rows) on the same dam break
  add_test(NAME cross_backend_still_preset COMMAND ${cross} ${validation_out}/cross_still steps serial 1 openmp 2 1e-10
                                                   10 --set method.preset=still_water --set method.surface_threshold=0.9)
  set_tests_properties(cross_backend_10_steps cross_backend_front cross_backend_still_preset
                       PROPERTIES LABELS validation PROCESSORS 2)
endif()

# `kmps bench` and `kmps run --steps` as a smoke test only: no timing is checked.
add_test(NAME bench_smoke COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/validation/bench_smoke.sh $<TARGET_FILE:kmps_cli>
                                  ${PROJECT_SOURCE_DIR}/cases ${validation_out}/bench_smoke)
set_tests_properties(bench_smoke PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2;OMP_PROC_BIND=false;PATH=/usr/bin:$ENV{PATH}")

# kmps-stability (a host-only developer's tool, not in CUDA builds): a still tank without gravity is neutral.
if(TARGET kmps_stability)
  add_test(NAME stability COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/validation/stability.sh $<TARGET_FILE:kmps_stability>
                                  ${validation_out}/stability)
  set_tests_properties(stability PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=1;OMP_PROC_BIND=false")
endif()

# Checkpoint and restart: exact continuation, what a restart refuses, SIGINT/SIGTERM/SIGKILL, unwritable output.
add_test(NAME restart COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/validation/restart.sh $<TARGET_FILE:kmps_cli>
                              ${PROJECT_SOURCE_DIR}/cases ${validation_out}/restart ${KMPS_PYTHON})
set_tests_properties(restart PROPERTIES PROCESSORS 2 ENVIRONMENT "OMP_PROC_BIND=false")

# Pictures: the free surface in the XDMF as ParaView reads it, and kmps render (3D by POV-Ray, 2D drawn here, the
# movie by ffmpeg). cmake/bootstrap.sh installs povray, ffmpeg and paraview; where pvpython is missing the ParaView
# test is replaced by one that fails and says so, rather than left out.
set(pictures_out ${PROJECT_BINARY_DIR}/validation/pictures)
set(pictures ${CMAKE_CURRENT_SOURCE_DIR}/validation/pictures.sh)
add_test(NAME pictures_runs COMMAND ${pictures} runs $<TARGET_FILE:kmps_cli> ${PROJECT_SOURCE_DIR}/cases ${pictures_out})
add_test(NAME pictures_render COMMAND ${pictures} render $<TARGET_FILE:kmps_cli> ${pictures_out} ${KMPS_PYTHON})
add_test(NAME pictures_xdmf
         COMMAND ${KMPS_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/validation/check_xdmf.py ${pictures_out}/3d ${pictures_out}/2d)
find_program(KMPS_PVPYTHON pvpython)
if(KMPS_PVPYTHON)
  add_test(NAME pictures_xdmf_paraview
           COMMAND ${KMPS_PVPYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/validation/check_xdmf.py --paraview ${pictures_out}/3d
                   ${pictures_out}/2d)
else()
  message(WARNING "kmps: pvpython not found (Debian: paraview); the test pictures_xdmf_paraview fails until it is")
  add_test(NAME pictures_xdmf_paraview COMMAND sh -c
           "echo 'pvpython not found: install Debian paraview (cmake/bootstrap.sh does) and re-run cmake' >&2; exit 1")
endif()
set_tests_properties(pictures_runs PROPERTIES FIXTURES_SETUP pictures)
set_tests_properties(pictures_render pictures_xdmf pictures_xdmf_paraview PROPERTIES FIXTURES_REQUIRED pictures)
set_tests_properties(pictures_runs pictures_render pictures_xdmf pictures_xdmf_paraview PROPERTIES
                     LABELS "validation;pictures" PROCESSORS 2
                     ENVIRONMENT "OMP_NUM_THREADS=2;OMP_PROC_BIND=false")
