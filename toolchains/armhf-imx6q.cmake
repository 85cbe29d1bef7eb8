# Cross build for the NXP i.MX6Q (four Cortex-A9, NEON, hard float) on Debian 12 multiarch:
#   dpkg --add-architecture armhf && apt-get install g++-arm-linux-gnueabihf qemu-user-static
#   plus the :armhf -dev packages (scripts/install-deps.sh does all of it).
# Test binaries run under qemu-arm-static through CMAKE_CROSSCOMPILING_EMULATOR, so ctest
# runs the ARM suite on the build machine.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR armv7l)
set(CMAKE_LIBRARY_ARCHITECTURE arm-linux-gnueabihf)

set(CMAKE_C_COMPILER arm-linux-gnueabihf-gcc)
set(CMAKE_CXX_COMPILER arm-linux-gnueabihf-g++)
set(CMAKE_C_FLAGS_INIT "-mcpu=cortex-a9 -mfpu=neon -mfloat-abi=hard")
set(CMAKE_CXX_FLAGS_INIT "-mcpu=cortex-a9 -mfpu=neon -mfloat-abi=hard")

# Debian multiarch: armhf libraries live in /usr/lib/arm-linux-gnueabihf, headers are
# shared in /usr/include with architecture-specific ones in /usr/include/arm-linux-gnueabihf.
set(CMAKE_FIND_ROOT_PATH /usr/arm-linux-gnueabihf /usr)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
set(CMAKE_IGNORE_PATH /usr/lib/x86_64-linux-gnu /lib/x86_64-linux-gnu)
set(PKG_CONFIG_EXECUTABLE arm-linux-gnueabihf-pkg-config CACHE FILEPATH "")

find_program(QEMU_ARM qemu-arm-static REQUIRED)
# The armhf libraries are installed multiarch (with /lib/ld-linux-armhf.so.3), so qemu needs
# no -L sysroot; pointing it at the cross toolchain's libc mixes two C libraries.
set(CMAKE_CROSSCOMPILING_EMULATOR ${QEMU_ARM})
