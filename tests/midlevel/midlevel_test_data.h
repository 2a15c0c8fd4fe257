#pragma once

// A tiny synthetic dataset and a tiny encoder training on it, shared by the
// mid-level tests (own encoders, proxy tasks, proxy evaluation).

#include <string>

#include "midlevel/own_encoder.h"
#include "tests/support/test_support.h"

namespace dmask::testing {

// 24 engine images (64 px) of a chair and a table under dir/data; returns
// that folder.
std::string TinyDataset(const TempDir& dir);

// A normal encoder of input 32 and width 4: 3 epochs of batch 4 on one
// thread, seeded by TrainingSeed().
MidlevelTrainingOptions TinyTraining(const std::string& dataset, const std::string& out);

}  // namespace dmask::testing
