dmask_add_library(dmask_index
  SRCS descriptor.cc exact_retrieval.cc fine_rerank.cc gallery.cc grey_png.cc mask_index.cc
       neighbour_search.cc query_mask.cc retrieval_sheet.cc template_matcher.cc
  DEPS dmask_dataset dmask_cache dmask_renderer dmask_util opencv_core
  PRIVATE_DEPS dmask_codec faiss opencv_imgproc lz4 PkgConfig::LIBDEFLATE Eigen3::Eigen)
