// Matrix Market files of the numerical substructure (structure.type
// matrix_market; services/numsub/structure_models). Handled: a matrix of
// bounded size with finite entries, or std::runtime_error naming the file;
// the structure built from it then validates or says why not.
#include "services/numsub/structure_models.hpp"
#include "tests/fuzz/fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace marths;
  const std::filesystem::path file = fuzz::write_input("matrix.mtx", data, size);
  numsub::SparseMat m;
  try {
    m = numsub::read_matrix_market(file.string());
  } catch (const std::runtime_error& e) {
    fuzz::require_names(e, file);
    return 0;
  }
  fuzz::require(m.rows() >= 1 && m.cols() >= 1, "an empty matrix was accepted");
  for (int k = 0; k < m.outerSize(); ++k)
    for (numsub::SparseMat::InnerIterator it(m, k); it; ++it) fuzz::require_finite(it.value(), "an entry");
  if (m.rows() != m.cols() || m.rows() > 4096) return 0;
  numsub::Structure s;
  s.M = m;
  s.K = m;
  s.C = numsub::SparseMat(m.rows(), m.cols());
  s.iota = Eigen::MatrixXd::Ones(m.rows(), 3);
  try {
    s.validate();
  } catch (const std::invalid_argument&) {
    // Asymmetric or not positive: refused with the entry named.
  }
  return 0;
}
