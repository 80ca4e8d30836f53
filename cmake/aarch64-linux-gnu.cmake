# Cross-compiles for 64-bit Arm Linux (Jetson Orin class) with Debian's
# crossbuild-essential-arm64, against a sysroot of Debian arm64 packages that
# scripts/check_aarch64.sh unpacks. Sysroot: $AIR_HLOC_AARCH64_SYSROOT, else
# build/aarch64-sysroot of this repository. Tests run under qemu-user.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)

# The environment rather than a cache variable: try_compile re-reads this file without the
# cache.
if(DEFINED ENV{AIR_HLOC_AARCH64_SYSROOT})
  set(AIR_HLOC_AARCH64_SYSROOT "$ENV{AIR_HLOC_AARCH64_SYSROOT}")
else()
  get_filename_component(AIR_HLOC_AARCH64_SYSROOT
    "${CMAKE_CURRENT_LIST_DIR}/../build/aarch64-sysroot" ABSOLUTE)
endif()
set(CMAKE_SYSROOT "${AIR_HLOC_AARCH64_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH "${AIR_HLOC_AARCH64_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
# Shared libraries' own dependencies (libgdal's, for OpenCV's imgcodecs) are looked up in
# the sysroot at link time too.
set(CMAKE_EXE_LINKER_FLAGS_INIT
  "-Wl,-rpath-link,${AIR_HLOC_AARCH64_SYSROOT}/usr/lib/aarch64-linux-gnu -Wl,-rpath-link,${AIR_HLOC_AARCH64_SYSROOT}/lib/aarch64-linux-gnu")
set(CMAKE_SHARED_LINKER_FLAGS_INIT "${CMAKE_EXE_LINKER_FLAGS_INIT}")
# The host's h5cc would describe the host's HDF5. With a wrapper that cannot run, FindHDF5
# searches the sysroot instead (Debian's hdf5/serial layout).
set(HDF5_C_COMPILER_EXECUTABLE /bin/false)
# ctest and the generated tool wrappers run target binaries through this.
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64-static -L "${AIR_HLOC_AARCH64_SYSROOT}")
