#!/usr/bin/env bash
# Builds the release library and installs it into a prefix, as a C/C++ renderer links it:
#
#   scripts/install.sh [--prefix DIR]        (default /usr/local; DESTDIR is honoured)
#
#   DIR/include/layered.h
#   DIR/lib/liblayered.a                      static, without debug info
#   DIR/lib/liblayered.so.X.Y.Z               shared, SONAME liblayered.so.0.MINOR (see build.rs)
#   DIR/lib/liblayered.so.0.MINOR -> liblayered.so.X.Y.Z
#   DIR/lib/liblayered.so -> liblayered.so.0.MINOR
#   DIR/lib/pkgconfig/layered.pc              shared (Libs.private: what the archive needs)
#   DIR/lib/pkgconfig/layered-static.pc       the archive and its system libraries
#   DIR/lib/cmake/layered/layeredConfig.cmake, layeredConfigVersion.cmake
#                                             targets layered::layered, layered::layered_static
#
# Cargo's target directory is $CARGO_TARGET_DIR or target/. Needs cargo, binutils (strip,
# readelf) and coreutils.
set -euo pipefail
cd "$(dirname "$0")/.."

usage() { sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; }
prefix=/usr/local
while (($#)); do
    case "$1" in
        --prefix) (($# >= 2)) || { echo "install.sh: --prefix needs a directory" >&2; exit 1; }
                  prefix=$2; shift 2 ;;
        --prefix=*) prefix=${1#--prefix=}; shift ;;
        -h|--help) usage; exit 0 ;;
        *) echo "install.sh: unknown argument '$1' (see --help)" >&2; exit 1 ;;
    esac
done
[ -n "$prefix" ] || { echo "install.sh: --prefix is empty" >&2; exit 1; }
# pkg-config and CMake files name the prefix: make it absolute and clean.
prefix=$(realpath -m "$prefix")
dest="${DESTDIR:-}$prefix"

version=$(sed -n 's/^version = "\(.*\)"$/\1/p' Cargo.toml | head -n 1)
[[ $version =~ ^[0-9]+\.[0-9]+\.[0-9]+$ ]] || { echo "install.sh: no version in Cargo.toml" >&2; exit 1; }

# Build; rustc prints the system libraries a program linking the archive needs (cargo replays
# the note when the build is already fresh).
log=$(mktemp)
trap 'rm -f "$log"' EXIT
if ! cargo rustc --release --lib -- --print native-static-libs 2>"$log"; then
    cat "$log" >&2
    exit 1
fi
native=$(sed -n 's/.*note: native-static-libs: //p' "$log" | tail -n 1)
[ -n "$native" ] || { cat "$log" >&2; echo "install.sh: rustc printed no native-static-libs" >&2; exit 1; }

built="${CARGO_TARGET_DIR:-target}/release"
soname=$(readelf -d "$built/liblayered.so" | sed -n 's/.*Library soname: \[\(.*\)\]/\1/p')
case "$soname" in
    liblayered.so.*) ;;
    *) echo "install.sh: $built/liblayered.so has no SONAME (build.rs sets it)" >&2; exit 1 ;;
esac
real="liblayered.so.$version"
case "$real" in
    "$soname".*|"$soname") ;;
    *) echo "install.sh: SONAME $soname does not prefix $real" >&2; exit 1 ;;
esac

install -d "$dest/include" "$dest/lib/pkgconfig" "$dest/lib/cmake/layered"
install -m 644 include/layered.h "$dest/include/layered.h"
# The release profile keeps line tables for backtraces, and the standard library's objects carry
# LLVM bitcode (for cross-language LTO); the installed archive needs neither: 27 MB -> 5 MB.
install -m 644 "$built/liblayered.a" "$dest/lib/liblayered.a"
strip --strip-debug --remove-section=.llvmbc --remove-section=.llvmcmd "$dest/lib/liblayered.a"
install -m 755 "$built/liblayered.so" "$dest/lib/$real"
strip --strip-debug "$dest/lib/$real"
ln -sfn "$real" "$dest/lib/$soname"
ln -sfn "$soname" "$dest/lib/liblayered.so"

description="Layered BSDFs (position-free Monte Carlo) behind a C ABI"
cat >"$dest/lib/pkgconfig/layered.pc" <<EOF
prefix=$prefix
libdir=\${prefix}/lib
includedir=\${prefix}/include

Name: layered
Description: $description
Version: $version
Cflags: -I\${includedir}
Libs: -L\${libdir} -llayered
Libs.private: $native
EOF
# -llayered picks the .so wherever both are installed, so static linking gets its own module
# that names the archive itself.
cat >"$dest/lib/pkgconfig/layered-static.pc" <<EOF
prefix=$prefix
libdir=\${prefix}/lib
includedir=\${prefix}/include

Name: layered-static
Description: $description (static library)
Version: $version
Cflags: -I\${includedir}
Libs: \${libdir}/liblayered.a $native
EOF

major=${version%%.*}
rest=${version#*.}
minor=${rest%%.*}
cmake_libs=$(printf '%s\n' $native | sed -n 's/^-l//p' | paste -sd ';' -)
cat >"$dest/lib/cmake/layered/layeredConfig.cmake" <<EOF
# liblayered $version: find_package(layered) gives layered::layered (shared) and
# layered::layered_static. Relocatable: paths are relative to this file.
get_filename_component(_layered_prefix "\${CMAKE_CURRENT_LIST_DIR}/../../.." ABSOLUTE)
set(layered_INCLUDE_DIRS "\${_layered_prefix}/include")
set(layered_ABI_VERSION $(sed -n 's/^#define LAYERED_ABI_VERSION //p' include/layered.h))
foreach(_layered_file include/layered.h lib/$real lib/liblayered.a)
  if(NOT EXISTS "\${_layered_prefix}/\${_layered_file}")
    set(layered_FOUND FALSE)
    set(layered_NOT_FOUND_MESSAGE "\${_layered_prefix}/\${_layered_file} is missing")
    return()
  endif()
endforeach()
if(NOT TARGET layered::layered)
  add_library(layered::layered SHARED IMPORTED)
  set_target_properties(layered::layered PROPERTIES
    IMPORTED_LOCATION "\${_layered_prefix}/lib/$real"
    IMPORTED_SONAME "$soname"
    INTERFACE_INCLUDE_DIRECTORIES "\${_layered_prefix}/include")
endif()
if(NOT TARGET layered::layered_static)
  add_library(layered::layered_static STATIC IMPORTED)
  set_target_properties(layered::layered_static PROPERTIES
    IMPORTED_LOCATION "\${_layered_prefix}/lib/liblayered.a"
    IMPORTED_LINK_INTERFACE_LANGUAGES "C"
    INTERFACE_INCLUDE_DIRECTORIES "\${_layered_prefix}/include"
    INTERFACE_LINK_LIBRARIES "$cmake_libs")
endif()
unset(_layered_prefix)
unset(_layered_file)
EOF
cat >"$dest/lib/cmake/layered/layeredConfigVersion.cmake" <<EOF
# Semver as for the SONAME: before 1.0 a request is met by the same 0.MINOR with at least its
# patch level; from 1.0 by the same major version. 64-bit only.
set(PACKAGE_VERSION "$version")
set(PACKAGE_VERSION_COMPATIBLE FALSE)
if(NOT PACKAGE_FIND_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
elseif(PACKAGE_FIND_VERSION_MAJOR EQUAL $major
       AND ($major GREATER 0 OR PACKAGE_FIND_VERSION_MINOR EQUAL $minor)
       AND NOT PACKAGE_FIND_VERSION VERSION_GREATER PACKAGE_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
endif()
if(PACKAGE_FIND_VERSION AND PACKAGE_FIND_VERSION VERSION_EQUAL PACKAGE_VERSION)
  set(PACKAGE_VERSION_EXACT TRUE)
endif()
if(CMAKE_SIZEOF_VOID_P AND NOT CMAKE_SIZEOF_VOID_P EQUAL 8)
  set(PACKAGE_VERSION "\${PACKAGE_VERSION} (64bit)")
  set(PACKAGE_VERSION_UNSUITABLE TRUE)
endif()
EOF

echo "installed liblayered $version (SONAME $soname) into ${DESTDIR:+$DESTDIR}$prefix" >&2
