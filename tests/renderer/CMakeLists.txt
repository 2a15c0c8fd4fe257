dmask_add_test(renderer_test
  SRCS dmask_renderer_test.cc
  DEPS dmask_renderer dmask_test_support opencv_imgproc)
dmask_add_test(mesh_io_test SRCS mesh_io_test.cc DEPS dmask_renderer dmask_test_support)
dmask_add_test(catalog_test SRCS catalog_test.cc
  DEPS dmask_renderer dmask_test_support opencv_imgproc PkgConfig::LIBZIP)
dmask_add_test(camera_test SRCS camera_test.cc DEPS dmask_renderer nlohmann_json::nlohmann_json)
dmask_add_test(scene_renderer_test SRCS scene_renderer_test.cc
  DEPS dmask_renderer dmask_test_support)
dmask_add_test(mask_test SRCS mask_test.cc DEPS dmask_renderer dmask_test_support)
