# FindMETIS.cmake — finds METIS 5 (the graph partitioner; Debian: libmetis-dev).
#
# Result variables:
#   METIS_FOUND          true when metis.h and the library were found
#   METIS_INCLUDE_DIRS   the directory holding metis.h
#   METIS_LIBRARIES      the library to link
#   METIS_VERSION        MAJOR.MINOR.SUBMINOR, read from metis.h
# Imported target:
#   METIS::METIS         the library with its include directory
# Hints: METIS_ROOT (a prefix; CMake's <Package>_ROOT search), or METIS_INCLUDE_DIR and
# METIS_LIBRARY set in the cache.
#
# Installed beside blendcoreConfig.cmake: a static libblendcore built with METIS needs the
# library at its consumers' link time.

find_path(METIS_INCLUDE_DIR NAMES metis.h PATH_SUFFIXES metis)
find_library(METIS_LIBRARY NAMES metis)

if(METIS_INCLUDE_DIR AND EXISTS "${METIS_INCLUDE_DIR}/metis.h")
  file(STRINGS "${METIS_INCLUDE_DIR}/metis.h" _metis_version_lines
       REGEX "^#define[ \t]+METIS_VER_(MAJOR|MINOR|SUBMINOR)[ \t]+[0-9]+")
  set(_metis_version_parts)
  foreach(_part MAJOR MINOR SUBMINOR)
    if(_metis_version_lines MATCHES "METIS_VER_${_part}[ \t]+([0-9]+)")
      list(APPEND _metis_version_parts "${CMAKE_MATCH_1}")
    endif()
  endforeach()
  list(LENGTH _metis_version_parts _metis_version_count)
  if(_metis_version_count EQUAL 3)
    list(JOIN _metis_version_parts "." METIS_VERSION)
  endif()
  unset(_metis_version_count)
  unset(_metis_version_lines)
  unset(_metis_version_parts)
endif()

include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(METIS
  REQUIRED_VARS METIS_LIBRARY METIS_INCLUDE_DIR
  VERSION_VAR METIS_VERSION)

if(METIS_FOUND)
  set(METIS_INCLUDE_DIRS "${METIS_INCLUDE_DIR}")
  set(METIS_LIBRARIES "${METIS_LIBRARY}")
  if(NOT TARGET METIS::METIS)
    add_library(METIS::METIS UNKNOWN IMPORTED)
    set_target_properties(METIS::METIS PROPERTIES
      IMPORTED_LOCATION "${METIS_LIBRARY}"
      INTERFACE_INCLUDE_DIRECTORIES "${METIS_INCLUDE_DIR}")
  endif()
endif()

mark_as_advanced(METIS_INCLUDE_DIR METIS_LIBRARY)
