# fpr_sim's compiled plant step (plant_step.cpp) as a Python extension module, configured and built by
# fpr_sim/setup.py, which passes FPR_CMAKE_DIR: fpr_control's share/fpr_control/cmake, where the suite's one
# recipe for a Pinocchio extension (pinocchio_module.cmake) is installed.
cmake_minimum_required(VERSION 3.16)
project(fpr_plant_step LANGUAGES CXX)
include(${FPR_CMAKE_DIR}/pinocchio_module.cmake)
fpr_pinocchio_module(_plant_step ${CMAKE_CURRENT_SOURCE_DIR}/plant_step.cpp fpr_sim)
