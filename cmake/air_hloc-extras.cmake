# Included by air_hloc's CMake config (catkin CFG_EXTRAS): air_hloc's public headers include
# Eigen, Ceres and OpenCV, so a package that uses them gets their include folders and
# libraries through air_hloc_INCLUDE_DIRS / air_hloc_LIBRARIES (and so catkin_*).
find_package(Eigen3 REQUIRED)
find_package(Ceres REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d)
list(APPEND air_hloc_INCLUDE_DIRS ${OpenCV_INCLUDE_DIRS})
list(APPEND air_hloc_LIBRARIES Eigen3::Eigen Ceres::ceres ${OpenCV_LIBS})
