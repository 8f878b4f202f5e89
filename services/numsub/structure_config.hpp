// The numerical substructure of a test definition: the validated
// `structure` section (common/config_structure.cpp) turned into matrices,
// elements and integrator options. Pure math, no DDS.
#pragma once

#include "common/config.hpp"
#include "services/numsub/integrators.hpp"

namespace marths::numsub {

struct ModelFromDefinition {
  Structure structure;        // interfaces in the order of structure.interfaces
  NonlinearElements elements;
  IntegratorOptions options;
  // integrator.method cvode: the offline reference (CvodeReference) instead
  // of a fixed-step StructuralIntegrator; lockstep only.
  bool cvode = false;
  CvodeOptions cvode_options;
  std::vector<int> sites;     // site key of each interface
  std::string description;    // one line for the log
};

// Builds a general model (every structure.type except sdof). Throws
// std::runtime_error naming the test file and the field when the matrices
// themselves are wrong (Matrix Market content, non-positive mass, ...).
ModelFromDefinition model_from_definition(const TestDefinition& t);

}  // namespace marths::numsub
