// Structural models for the numerical substructure at scale (paper Eq. 2):
//   M u'' + C u' + K u + R_nl(u, u') = -M iota a_g - sum_i S_i^T T_i^T r_E,i
// stored sparse so that a 20 000-DOF frame costs O(nnz) per matrix product.
// Generators, a Matrix Market reader and damping builders; no integration here.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/SparseCore>

#include "services/numsub/numsub_model.hpp"

namespace marths::numsub {

using SparseMat = Eigen::SparseMatrix<double>;  // column-major, CSC like SUNSparseMatrix

// One experimental interface: which model DOFs it touches and how they map to
// the six Cartesian DOFs (x, y, z, rx, ry, rz) of the loading box:
//   x_cart = T u_b,   and by virtual work the model sees f_b = T^T r_E.
// Any subset of the six can be driven: a zero row of T is a DOF the model does
// not move.
struct Interface {
  std::string name;
  std::vector<Eigen::Index> dofs;  // nb model DOF indices
  Eigen::MatrixXd T;               // 6 x nb
};

struct Structure {
  SparseMat M, C, K;                  // n x n
  Eigen::MatrixXd iota;               // n x 3: ground acceleration influence (x, y, z)
  std::vector<Interface> interfaces;  // zero or more

  Eigen::Index dofs() const { return M.rows(); }
  // Throws std::invalid_argument naming the field: sizes, non-finite entries,
  // asymmetric M, non-positive diagonal of M, interface DOF out of range or T
  // not 6 x nb.
  void validate() const;
  // true when M has no off-diagonal entry (lumped mass): M^-1 is then a vector
  // and the first-order Jacobian stays as sparse as K.
  bool lumped_mass() const;
};

// Matrix Market "coordinate real general|symmetric" (also "integer"). Symmetric
// files store one triangle; the other is mirrored. Errors name the file and the
// line. Throws std::runtime_error (I/O, format, a size past 10 000 000 rows or
// columns) with "path:line: ...".
SparseMat read_matrix_market(const std::string& path);

// Shear building: floor i (0 = first floor) has mass masses[i] and the story
// below it stiffness story_k[i]. One lateral DOF per floor along `direction`
// (0..2); the ground drives all of them (iota column = 1). No damping (C = 0):
// apply one of the damping builders below.
Structure make_shear_building(const std::vector<double>& masses,
                              const std::vector<double>& story_k, int direction = 0);

// 2D moment frame in the x-z plane, Euler-Bernoulli beam-columns, rigid joints,
// fixed base. Nodes: (stories) x (bays + 1), DOFs per node (ux, uz, ry), so
// n = 3 * stories * (bays + 1). Lumped masses: floor_mass spread evenly over
// the floor's nodes (translations), plus each element's own mass rho_A * L by
// HRZ lumping (L/2 per end translation, rho_A L^3 / 78 rotation) so that M is
// positive definite. Ground motion drives ux (iota x) and uz (iota z).
struct Frame2dSpec {
  int bays = 1, stories = 1;
  double bay_width = 6.0, story_height = 3.5;  // m
  double E = 2.0e11;                           // Pa
  double A_col = 1.0e-2, I_col = 1.0e-4;       // m^2, m^4
  double A_beam = 8.0e-3, I_beam = 2.0e-4;
  double rho_A = 80.0;                         // kg/m, element self mass
  double floor_mass = 2.0e4;                   // kg per floor
};
Structure make_frame2d(const Frame2dSpec& spec);
// DOF index of node (story s = 1..stories, column line c = 0..bays), local dof 0..2.
Eigen::Index frame2d_dof(const Frame2dSpec& spec, int story, int column, int local);

// 3D moment frame, Euler-Bernoulli beam-columns with torsion, rigid joints,
// fixed base. Nodes: (stories) x (bays + 1) x (bays_y + 1), six DOFs per node
// (ux, uy, uz, rx, ry, rz), n = 6 * stories * (bays + 1) * (bays_y + 1).
// Columns along z, beams along x and y; both bending axes of a member use its
// I (doubly symmetric sections), torsion G J. Lumped masses: floor_mass over
// the floor's nodes (three translations) plus each element's rho_A L (HRZ:
// half per end translation, rho_A L^3 / 78 for each rotation, so M is
// positive definite). Ground motion drives ux, uy, uz (iota x, y, z).
struct Frame3dSpec {
  int bays = 1, bays_y = 1, stories = 1;
  double bay_width = 6.0, bay_width_y = 6.0, story_height = 3.5;  // m
  double E = 2.0e11, G = 7.7e10;                                  // Pa
  double A_col = 1.0e-2, I_col = 1.0e-4, J_col = 2.0e-4;          // m^2, m^4
  double A_beam = 8.0e-3, I_beam = 2.0e-4, J_beam = 1.0e-5;
  double rho_A = 80.0;                                            // kg/m
  double floor_mass = 2.0e4;                                      // kg per floor
};
Structure make_frame3d(const Frame3dSpec& spec);
// DOF index of node (story 1..stories, x line 0..bays, y line 0..bays_y), local dof 0..5.
Eigen::Index frame3d_dof(const Frame3dSpec& spec, int story, int cx, int cy, int local);

// The RTHS benchmark reference structure (3-DOF condensed frame), case 1 by
// default: 1000 kg per floor, K as published, no damping (apply one).
Structure make_benchmark_3dof(double floor_mass = 1000.0);

// Rayleigh damping C = a0 M + a1 K with ratio zeta1 at f1 and zeta2 at f2 (Hz).
void apply_rayleigh(Structure& s, double f1_hz, double zeta1, double f2_hz, double zeta2);
// Modal damping C = M Phi diag(2 zeta_i w_i) Phi^T M (Phi M-orthonormal). Dense
// eigen-decomposition, so limited to max_dofs (default 3000). `ratios` has one
// entry per mode or a single entry used for all.
void apply_modal_damping(Structure& s, const std::vector<double>& ratios, int max_dofs = 3000);

// Undamped natural frequencies (rad/s, ascending) and M-orthonormal mode shapes
// (dense; small models).
struct Modes {
  Eigen::VectorXd omega;
  Eigen::MatrixXd phi;
};
Modes modal_analysis(const Structure& s, int max_dofs = 3000);

// Assembled boundary influence B (n x 6 k) over all interfaces, interface i in
// columns 6i..6i+5: B = S_i^T T_i^T, so the force term is -B r and x_i = B_i^T u.
SparseMat boundary_matrix(const Structure& s);

// Dense LinearModel for the existing Integrator (one interface; small models).
LinearModel to_linear_model(const Structure& s, std::size_t interface = 0);

}  // namespace marths::numsub
