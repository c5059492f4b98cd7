# fpr_pinocchio_module(<target> <source> <package>): a Python extension module <target> built from <source>
# against whichever Pinocchio is installed, written to FPR_BRIDGE_OUTPUT_DIR. The one recipe of the suite's
# compiled extensions (fpr_control's bridge, fpr_sim's plant step); installed to share/fpr_control/cmake so
# that another package's src/CMakeLists.txt includes it. The setup.py that configures it (through
# cmake_extension.py, installed beside it) passes the interpreter (Python_EXECUTABLE), the output folder
# (FPR_BRIDGE_OUTPUT_DIR) and, when they are installed, the pip wheels' CMake folders (FPR_WHEEL_PREFIXES:
# pin's cmeel prefix, pybind11's) as the last places to look. Pinocchio is taken from the first of:
#   1. a CMake package `pinocchio` on the environment's prefixes (CMAKE_PREFIX_PATH, PATH, system:
#      a ROS 2 install's ros-jazzy-pinocchio, robotpkg, a source build);
#   2. pkg-config `pinocchio` (PKG_CONFIG_PATH);
#   3. the pip wheel's cmeel prefix (its fixed layout).
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

function(fpr_pinocchio_module target source package)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pinocchio CONFIG QUIET)
  if(pinocchio_FOUND)
    set(pinocchio_from "CMake package ${pinocchio_DIR}")
  else()
    find_package(PkgConfig QUIET)
    if(PKG_CONFIG_FOUND)
      pkg_check_modules(PINOCCHIO_PC QUIET IMPORTED_TARGET pinocchio)
    endif()
    if(PINOCCHIO_PC_FOUND)
      set(pinocchio_from "pkg-config pinocchio.pc ${PINOCCHIO_PC_PREFIX}")
    else()
      # The wheel's own CMake package cannot be used (it needs urdfdom_headers' CMake files, which no
      # wheel ships): its layout is fixed, so name its pieces.
      find_path(FPR_WHEEL_PINOCCHIO_INCLUDE pinocchio/multibody.hpp PATHS ${FPR_WHEEL_PREFIXES}
                PATH_SUFFIXES include NO_DEFAULT_PATH)
      find_path(FPR_WHEEL_EIGEN_INCLUDE Eigen/Core PATHS ${FPR_WHEEL_PREFIXES} PATH_SUFFIXES include/eigen3
                NO_DEFAULT_PATH)
      find_library(FPR_WHEEL_PINOCCHIO_LIB pinocchio_default PATHS ${FPR_WHEEL_PREFIXES} PATH_SUFFIXES lib
                   NO_DEFAULT_PATH)
      find_library(FPR_WHEEL_BOOST_SERIALIZATION_LIB boost_serialization PATHS ${FPR_WHEEL_PREFIXES}
                   PATH_SUFFIXES lib NO_DEFAULT_PATH)
      if(NOT (FPR_WHEEL_PINOCCHIO_INCLUDE AND FPR_WHEEL_EIGEN_INCLUDE AND FPR_WHEEL_PINOCCHIO_LIB
              AND FPR_WHEEL_BOOST_SERIALIZATION_LIB))
        message(FATAL_ERROR "${package} needs Pinocchio's C++ library and headers: none found as a CMake package "
                "(CMAKE_PREFIX_PATH, PATH), through pkg-config (PKG_CONFIG_PATH: pinocchio.pc) or in the pip "
                "wheel `pin` (FPR_WHEEL_PREFIXES='${FPR_WHEEL_PREFIXES}'). Install one: rosdep install "
                "--from-paths . --ignore-src (ros-jazzy-pinocchio), or pip install pin.")
      endif()
      add_library(fpr_wheel_pinocchio INTERFACE)
      target_include_directories(fpr_wheel_pinocchio INTERFACE ${FPR_WHEEL_PINOCCHIO_INCLUDE}
                                 ${FPR_WHEEL_EIGEN_INCLUDE})
      target_link_libraries(fpr_wheel_pinocchio INTERFACE ${FPR_WHEEL_PINOCCHIO_LIB}
                            ${FPR_WHEEL_BOOST_SERIALIZATION_LIB})
      # pinocchio::pinocchio_default's compile definitions (the wheel's CMake export), less collision
      target_compile_definitions(fpr_wheel_pinocchio INTERFACE PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION
                                 BOOST_MPL_LIMIT_LIST_SIZE=30 BOOST_MPL_LIMIT_VECTOR_SIZE=30
                                 BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS BOOST_FUSION_INVOKE_MAX_ARITY=12)
      set(pinocchio_from "the pip wheel ${FPR_WHEEL_PINOCCHIO_LIB}")
    endif()
  endif()

  list(APPEND CMAKE_PREFIX_PATH ${FPR_WHEEL_PREFIXES})
  find_package(pybind11 CONFIG REQUIRED)

  # NO_EXTRAS: no link-time optimisation (it adds minutes to the build of one file)
  pybind11_add_module(${target} MODULE NO_EXTRAS ${source})
  set_target_properties(${target} PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  target_compile_options(${target} PRIVATE -O2 -Wno-deprecated-declarations)
  if(TARGET fpr_wheel_pinocchio)
    target_link_libraries(${target} PRIVATE fpr_wheel_pinocchio)
  elseif(PINOCCHIO_PC_FOUND)
    target_link_libraries(${target} PRIVATE PkgConfig::PINOCCHIO_PC)
  elseif(TARGET pinocchio::pinocchio_default)
    target_link_libraries(${target} PRIVATE pinocchio::pinocchio_default)
  else()
    target_link_libraries(${target} PRIVATE pinocchio::pinocchio)
  endif()
  # The module is copied, not installed: keep the build RPATH (the library folders it links to).
  set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${FPR_BRIDGE_OUTPUT_DIR}"
                        BUILD_WITH_INSTALL_RPATH OFF SKIP_BUILD_RPATH OFF)
  message(STATUS "${package} ${target}: Pinocchio from ${pinocchio_from}")
endfunction()
