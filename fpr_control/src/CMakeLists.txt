# fpr_control's C++ bridge to Pinocchio (pinocchio_bridge.cpp) as a Python extension module, configured and
# built by fpr_control/setup.py; the recipe (where Pinocchio is looked for) is pinocchio_module.cmake's.
cmake_minimum_required(VERSION 3.16)
project(fpr_pinocchio_bridge LANGUAGES CXX)
include(${CMAKE_CURRENT_SOURCE_DIR}/pinocchio_module.cmake)
fpr_pinocchio_module(_pinocchio_bridge ${CMAKE_CURRENT_SOURCE_DIR}/pinocchio_bridge.cpp fpr_control)
