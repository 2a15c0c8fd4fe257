# The category table is data: it is embedded from the .tsv at build time.
set(DMASK_CATEGORY_TSV ${CMAKE_CURRENT_SOURCE_DIR}/data/pix3d_categories.tsv)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${DMASK_CATEGORY_TSV})
file(READ ${DMASK_CATEGORY_TSV} DMASK_CATEGORY_TSV_TEXT)
configure_file(data/category_map_data.cc.in ${CMAKE_CURRENT_BINARY_DIR}/category_map_data.cc @ONLY)

dmask_add_library(dmask_renderer
  SRCS camera.cc category_map.cc ${CMAKE_CURRENT_BINARY_DIR}/category_map_data.cc
       dmask_renderer.cc java_properties.cc library.cc mask.cc mesh.cc mesh_io.cc
       raycaster.cc scene_renderer.cc sh3f_catalog.cc zip_archive.cc
  DEPS dmask_util embree opencv_core Eigen3::Eigen absl::strings absl::str_format absl::status absl::statusor
  PRIVATE_DEPS assimp::assimp opencv_imgproc PkgConfig::LIBZIP)
