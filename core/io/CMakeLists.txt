# Map files and pictures: map_server YAML + images, .npy arrays, PNG heatmaps.
add_library(fcmi_io STATIC
  src/files.cpp
  src/font5x7.cpp
  src/heatmap.cpp
  src/map_image.cpp
  src/map_io.cpp
  src/map_yaml.cpp
  src/npy.cpp
  src/pnm.cpp
  src/raster.cpp
)
target_include_directories(fcmi_io
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${STB_INCLUDE_DIR})
target_link_libraries(fcmi_io
  PUBLIC fcmi_core
  PRIVATE yaml-cpp ${STB_LIBRARY} PNG::PNG)
