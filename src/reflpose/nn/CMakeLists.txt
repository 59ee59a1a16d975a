reflpose_module(nn
  SOURCES feature_net.cc feature_training.cc feature_extractor.cc sfs_net.cc sfs_training.cc
  DEPS reflpose_core ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json)

reflpose_test(nn_test
  SOURCES feature_net_test.cc sfs_net_test.cc
  DEPS reflpose_nn)
