# The case reader uses toml++, which nvcc cannot parse (marzer/tomlplusplus#213): it is compiled for the host
# alone and sees no Kokkos header.
add_library(kmps_case STATIC kmps/io/Case.cpp)
target_include_directories(kmps_case PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kmps_case PRIVATE tomlplusplus::tomlplusplus)
set_target_properties(kmps_case PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(kmps_case PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)
if(CMAKE_CXX_COMPILER MATCHES "nvcc_wrapper")
  target_compile_options(kmps_case PRIVATE --host-only)
endif()

# hypre (optional): BoomerAMG-preconditioned CG as solver.method = "amg-pcg". Host code, like the case reader.
add_library(kmps_hypre STATIC kmps/HyprePCG.cpp)
target_include_directories(kmps_hypre PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(kmps_hypre PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)
if(CMAKE_CXX_COMPILER MATCHES "nvcc_wrapper")
  target_compile_options(kmps_hypre PRIVATE --host-only)
endif()
if(KMPS_HAVE_HYPRE)
  target_compile_definitions(kmps_hypre PUBLIC KMPS_HAVE_HYPRE)
  target_include_directories(kmps_hypre SYSTEM PRIVATE ${HYPRE_INCLUDE_DIR})
  target_link_libraries(kmps_hypre PRIVATE ${HYPRE_LIBRARY} MPI::MPI_CXX MPI::MPI_C)
  target_compile_definitions(kmps_case PRIVATE KMPS_HAVE_HYPRE)
endif()

# The deflated CG's coarse problem: Eigen's sparse LDL^T, host code.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
add_library(kmps_coarse STATIC kmps/CoarseSolver.cpp)
target_include_directories(kmps_coarse PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kmps_coarse PRIVATE Eigen3::Eigen)
set_target_properties(kmps_coarse PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(kmps_coarse PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)
if(CMAKE_CXX_COMPILER MATCHES "nvcc_wrapper")
  target_compile_options(kmps_coarse PRIVATE --host-only)
endif()

add_library(kmps
  kmps/io/Bench.cpp
  kmps/io/Checkpoint.cpp
  kmps/io/Compare.cpp
  kmps/Geometry.cpp
  kmps/io/Output.cpp
  kmps/io/Run.cpp
  kmps/Solver.cpp
  kmps/SolverSerial.cpp
  kmps/SolverOpenMP.cpp
  kmps/SolverCuda.cpp
  kmps/surface/Surface.cpp
  kmps/render/Image.cpp
  kmps/render/MeshExport.cpp
  kmps/render/Render.cpp)
target_include_directories(kmps PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
find_package(ZLIB REQUIRED)
target_link_libraries(kmps PUBLIC kmps_case kmps_hypre kmps_coarse Kokkos::kokkos Kokkos::kokkoskernels hdf5::hdf5 ZLIB::ZLIB)
if(KMPS_ENABLE_MPI)
  # HDF5's MPI flavour (the frames written by every rank) includes mpi.h.
  target_link_libraries(kmps PUBLIC MPI::MPI_CXX)
endif()
target_compile_options(kmps PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)

add_executable(kmps_cli app/main.cpp)
set_target_properties(kmps_cli PROPERTIES OUTPUT_NAME kmps RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
target_link_libraries(kmps_cli PRIVATE kmps)
target_compile_definitions(kmps_cli PRIVATE KMPS_VERSION="${PROJECT_VERSION}" KMPS_BUILD_TYPE="${CMAKE_BUILD_TYPE}")
# The git hash printed in the banner, taken at every build (cmake/GitHash.cmake): a build after a new commit
# names that commit without a new configure.
set(kmps_git_header ${CMAKE_CURRENT_BINARY_DIR}/generated/KmpsGitHash.hpp)
add_custom_target(kmps_git_hash
                  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${kmps_git_header}
                          -P ${PROJECT_SOURCE_DIR}/cmake/GitHash.cmake
                  BYPRODUCTS ${kmps_git_header} VERBATIM)
add_dependencies(kmps_cli kmps_git_hash)
target_include_directories(kmps_cli PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_compile_options(kmps_cli PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)

# The distributed building blocks (KMPS_ENABLE_MPI): particles across ranks on Cabana, the distributed PPE.
if(KMPS_ENABLE_MPI)
  add_library(kmps_mpi STATIC kmps/mpi/Decomposition.cpp kmps/mpi/FramesOnRanks.cpp kmps/mpi/RunOnRanks.cpp)
  target_link_libraries(kmps_mpi PUBLIC kmps Cabana::Core MPI::MPI_CXX)
  target_compile_definitions(kmps_mpi PUBLIC KMPS_HAVE_MPI)
  target_compile_options(kmps_mpi PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)
  # `mpirun -np N kmps run CASE`: the step loop on ranks.
  target_link_libraries(kmps_cli PRIVATE kmps_mpi)
endif()

# A developer's tool: the linear stability of a state at rest (README, Still water); serial, host only.
if(NOT CMAKE_CXX_COMPILER MATCHES "nvcc_wrapper")
  add_executable(kmps_stability app/stability.cpp)
  set_target_properties(kmps_stability PROPERTIES OUTPUT_NAME kmps-stability
                                                  RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  target_link_libraries(kmps_stability PRIVATE kmps Eigen3::Eigen)
  target_compile_options(kmps_stability PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)
endif()
