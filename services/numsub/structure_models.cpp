#include "services/numsub/structure_models.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include <Eigen/Eigenvalues>

namespace marths::numsub {

namespace {

std::string num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

void require_positive(const char* where, const char* field, double v) {
  if (!(std::isfinite(v) && v > 0.0)) {
    throw std::invalid_argument(std::string(where) + ": " + field + " = " + num(v) +
                                ", must be positive");
  }
}

void require_finite(const char* name, const SparseMat& m) {
  for (int k = 0; k < m.outerSize(); ++k) {
    for (SparseMat::InnerIterator it(m, k); it; ++it) {
      if (!std::isfinite(it.value())) {
        throw std::invalid_argument(std::string("structure: ") + name + "(" +
                                    std::to_string(it.row()) + "," + std::to_string(it.col()) +
                                    ") = " + num(it.value()));
      }
    }
  }
}

SparseMat from_triplets(Eigen::Index n, const std::vector<Eigen::Triplet<double>>& t) {
  SparseMat m(n, n);
  m.setFromTriplets(t.begin(), t.end());
  m.makeCompressed();
  return m;
}

}  // namespace

bool Structure::lumped_mass() const {
  for (int k = 0; k < M.outerSize(); ++k) {
    for (SparseMat::InnerIterator it(M, k); it; ++it) {
      if (it.row() != it.col() && it.value() != 0.0) return false;
    }
  }
  return true;
}

void Structure::validate() const {
  const Eigen::Index n = M.rows();
  if (n == 0) throw std::invalid_argument("structure: M is empty");
  auto square = [n](const char* name, const SparseMat& m) {
    if (m.rows() != n || m.cols() != n) {
      throw std::invalid_argument(std::string("structure: ") + name + " is " +
                                  std::to_string(m.rows()) + "x" + std::to_string(m.cols()) +
                                  ", must be " + std::to_string(n) + "x" + std::to_string(n));
    }
  };
  square("M", M);
  square("C", C);
  square("K", K);
  if (iota.rows() != n || iota.cols() != 3) {
    throw std::invalid_argument("structure: iota is " + std::to_string(iota.rows()) + "x" +
                                std::to_string(iota.cols()) + ", must be " + std::to_string(n) +
                                "x3");
  }
  require_finite("M", M);
  require_finite("C", C);
  require_finite("K", K);
  if (!iota.allFinite()) throw std::invalid_argument("structure: iota has a non-finite entry");
  const SparseMat asym = SparseMat(M.transpose()) - M;
  double mmax = 0.0;
  for (int k = 0; k < M.outerSize(); ++k)
    for (SparseMat::InnerIterator it(M, k); it; ++it) mmax = std::max(mmax, std::abs(it.value()));
  for (int k = 0; k < asym.outerSize(); ++k) {
    for (SparseMat::InnerIterator it(asym, k); it; ++it) {
      if (std::abs(it.value()) > 1e-12 * mmax) {
        throw std::invalid_argument("structure: M is not symmetric at (" +
                                    std::to_string(it.row()) + "," + std::to_string(it.col()) +
                                    ")");
      }
    }
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(M.coeff(i, i) > 0.0)) {
      throw std::invalid_argument("structure: M(" + std::to_string(i) + "," + std::to_string(i) +
                                  ") = " + num(M.coeff(i, i)) + ", must be positive");
    }
  }
  for (std::size_t f = 0; f < interfaces.size(); ++f) {
    const Interface& itf = interfaces[f];
    const std::string who = "structure: interface " + std::to_string(f) + " '" + itf.name + "'";
    if (itf.T.rows() != 6 || itf.T.cols() != static_cast<Eigen::Index>(itf.dofs.size())) {
      throw std::invalid_argument(who + ": T is " + std::to_string(itf.T.rows()) + "x" +
                                  std::to_string(itf.T.cols()) + ", must be 6x" +
                                  std::to_string(itf.dofs.size()));
    }
    if (!itf.T.allFinite()) throw std::invalid_argument(who + ": T has a non-finite entry");
    for (Eigen::Index d : itf.dofs) {
      if (d < 0 || d >= n) {
        throw std::invalid_argument(who + ": dof " + std::to_string(d) + " outside 0.." +
                                    std::to_string(n - 1));
      }
    }
  }
}

namespace {
constexpr long kMaxMatrixMarketSize = 10000000;
}  // namespace

SparseMat read_matrix_market(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::string line;
  long lineno = 0;
  auto fail = [&](const std::string& what) -> void {
    throw std::runtime_error(path + ":" + std::to_string(lineno) + ": " + what);
  };
  if (!std::getline(in, line)) {
    lineno = 1;
    fail("empty file");
  }
  ++lineno;
  std::istringstream hdr(line);
  std::string banner, object, format, field, symmetry;
  hdr >> banner >> object >> format >> field >> symmetry;
  for (std::string* s : {&object, &format, &field, &symmetry})
    for (char& c : *s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (banner != "%%MatrixMarket" || object != "matrix") fail("not a Matrix Market matrix header");
  if (format != "coordinate") fail("format '" + format + "' unsupported, need coordinate");
  if (field != "real" && field != "integer" && field != "double") {
    fail("field '" + field + "' unsupported, need real or integer");
  }
  if (symmetry != "general" && symmetry != "symmetric") {
    fail("symmetry '" + symmetry + "' unsupported, need general or symmetric");
  }
  const bool sym = symmetry == "symmetric";
  long rows = -1, cols = -1, nnz = -1;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '%') continue;
    std::istringstream ss(line);
    if (!(ss >> rows >> cols >> nnz) || rows <= 0 || cols <= 0 || nnz < 0) {
      fail("bad size line '" + line + "'");
    }
    // The test definition's check of the header allows as many; Eigen's
    // indices are int, and the matrix's index arrays are allocated from it.
    if (rows > kMaxMatrixMarketSize || cols > kMaxMatrixMarketSize) {
      fail("size " + std::to_string(rows) + " x " + std::to_string(cols) + " is larger than " +
           std::to_string(kMaxMatrixMarketSize) + " x " + std::to_string(kMaxMatrixMarketSize));
    }
    break;
  }
  if (rows < 0) fail("missing size line");
  // A symmetric file stores the lower triangle; its mirror must be inside too.
  if (sym && rows != cols) {
    fail("symmetric matrix of size " + std::to_string(rows) + " x " + std::to_string(cols) + " is not square");
  }
  std::vector<Eigen::Triplet<double>> t;
  // A corrupt nnz must not allocate before the entries prove it: the
  // vector grows with what is read.
  t.reserve(static_cast<std::size_t>(std::min(nnz, 1L << 20) * (sym ? 2 : 1)));
  long read = 0;
  while (read < nnz && std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '%') continue;
    std::istringstream ss(line);
    long i = 0, j = 0;
    double v = 0.0;
    if (!(ss >> i >> j >> v)) fail("bad entry '" + line + "'");
    if (i < 1 || i > rows || j < 1 || j > cols) {
      fail("index (" + std::to_string(i) + "," + std::to_string(j) + ") outside " +
           std::to_string(rows) + "x" + std::to_string(cols));
    }
    if (!std::isfinite(v)) fail("non-finite value");
    if (sym && j > i) fail("symmetric file has an upper-triangle entry");
    t.emplace_back(i - 1, j - 1, v);
    if (sym && i != j) t.emplace_back(j - 1, i - 1, v);
    ++read;
  }
  if (read < nnz) {
    fail("expected " + std::to_string(nnz) + " entries, found " + std::to_string(read));
  }
  SparseMat m(rows, cols);
  m.setFromTriplets(t.begin(), t.end());  // duplicates are summed, as the format allows
  m.makeCompressed();
  return m;
}

Structure make_shear_building(const std::vector<double>& masses,
                              const std::vector<double>& story_k, int direction) {
  if (masses.empty()) throw std::invalid_argument("make_shear_building: masses is empty");
  if (masses.size() != story_k.size()) {
    throw std::invalid_argument("make_shear_building: " + std::to_string(masses.size()) +
                                " masses but " + std::to_string(story_k.size()) +
                                " story stiffnesses");
  }
  if (direction < 0 || direction > 2) {
    throw std::invalid_argument("make_shear_building: direction = " + std::to_string(direction) +
                                ", must be 0..2");
  }
  const auto n = static_cast<Eigen::Index>(masses.size());
  std::vector<Eigen::Triplet<double>> tm, tk;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double m = masses[static_cast<std::size_t>(i)];
    const double k = story_k[static_cast<std::size_t>(i)];
    require_positive("make_shear_building", ("masses[" + std::to_string(i) + "]").c_str(), m);
    require_positive("make_shear_building", ("story_k[" + std::to_string(i) + "]").c_str(), k);
    tm.emplace_back(i, i, m);
    // Story i joins floor i-1 (or the ground) to floor i.
    tk.emplace_back(i, i, k);
    if (i > 0) {
      tk.emplace_back(i - 1, i - 1, k);
      tk.emplace_back(i - 1, i, -k);
      tk.emplace_back(i, i - 1, -k);
    }
  }
  Structure s;
  s.M = from_triplets(n, tm);
  s.K = from_triplets(n, tk);
  s.C = SparseMat(n, n);
  s.iota = Eigen::MatrixXd::Zero(n, 3);
  s.iota.col(direction).setOnes();
  return s;
}

Eigen::Index frame2d_dof(const Frame2dSpec& spec, int story, int column, int local) {
  return 3 * (static_cast<Eigen::Index>(story - 1) * (spec.bays + 1) + column) + local;
}

Structure make_frame2d(const Frame2dSpec& p) {
  const char* w = "make_frame2d";
  if (p.bays < 1) throw std::invalid_argument("make_frame2d: bays = " + std::to_string(p.bays));
  if (p.stories < 1) {
    throw std::invalid_argument("make_frame2d: stories = " + std::to_string(p.stories));
  }
  require_positive(w, "bay_width", p.bay_width);
  require_positive(w, "story_height", p.story_height);
  require_positive(w, "E", p.E);
  require_positive(w, "A_col", p.A_col);
  require_positive(w, "I_col", p.I_col);
  require_positive(w, "A_beam", p.A_beam);
  require_positive(w, "I_beam", p.I_beam);
  require_positive(w, "rho_A", p.rho_A);
  if (!(std::isfinite(p.floor_mass) && p.floor_mass >= 0.0)) {
    throw std::invalid_argument("make_frame2d: floor_mass = " + num(p.floor_mass) +
                                ", must be non-negative");
  }
  const Eigen::Index n = 3 * static_cast<Eigen::Index>(p.stories) * (p.bays + 1);
  std::vector<Eigen::Triplet<double>> tk, tm;
  tk.reserve(static_cast<std::size_t>(n) * 24);
  // Element from node a to node b (global dof base or -1 for the fixed base),
  // direction cosines (c, s) in the x-z plane.
  auto element = [&](Eigen::Index a, Eigen::Index b, double L, double c, double s, double A,
                     double I) {
    const double EA = p.E * A / L, EI = p.E * I;
    const double k1 = 12 * EI / (L * L * L), k2 = 6 * EI / (L * L), k3 = 4 * EI / L,
                 k4 = 2 * EI / L;
    Eigen::Matrix<double, 6, 6> kl;
    kl << EA, 0, 0, -EA, 0, 0,       //
        0, k1, k2, 0, -k1, k2,       //
        0, k2, k3, 0, -k2, k4,       //
        -EA, 0, 0, EA, 0, 0,         //
        0, -k1, -k2, 0, k1, -k2,     //
        0, k2, k4, 0, -k2, k3;
    Eigen::Matrix<double, 6, 6> r = Eigen::Matrix<double, 6, 6>::Zero();
    for (int e = 0; e < 2; ++e) {
      r(3 * e, 3 * e) = c;
      r(3 * e, 3 * e + 1) = s;
      r(3 * e + 1, 3 * e) = -s;
      r(3 * e + 1, 3 * e + 1) = c;
      r(3 * e + 2, 3 * e + 2) = 1.0;
    }
    const Eigen::Matrix<double, 6, 6> kg = r.transpose() * kl * r;
    const std::array<Eigen::Index, 2> base{a, b};
    for (int i = 0; i < 6; ++i) {
      const Eigen::Index bi = base[static_cast<std::size_t>(i / 3)];
      if (bi < 0) continue;
      for (int j = 0; j < 6; ++j) {
        const Eigen::Index bj = base[static_cast<std::size_t>(j / 3)];
        if (bj < 0) continue;
        tk.emplace_back(bi + i % 3, bj + j % 3, kg(i, j));
      }
    }
    // HRZ lumped self mass: half the element to each end, rotary mL^2/78.
    const double me = p.rho_A * L;
    for (Eigen::Index nb : base) {
      if (nb < 0) continue;
      tm.emplace_back(nb, nb, me / 2);
      tm.emplace_back(nb + 1, nb + 1, me / 2);
      tm.emplace_back(nb + 2, nb + 2, me * L * L / 78.0);
    }
  };
  for (int st = 1; st <= p.stories; ++st) {
    for (int c = 0; c <= p.bays; ++c) {
      const Eigen::Index top = frame2d_dof(p, st, c, 0);
      const Eigen::Index bot = st == 1 ? -1 : frame2d_dof(p, st - 1, c, 0);
      element(bot, top, p.story_height, 0.0, 1.0, p.A_col, p.I_col);  // column, bottom to top
      const double mnode = p.floor_mass / (p.bays + 1);
      tm.emplace_back(top, top, mnode);
      tm.emplace_back(top + 1, top + 1, mnode);
    }
    for (int c = 0; c < p.bays; ++c) {
      element(frame2d_dof(p, st, c, 0), frame2d_dof(p, st, c + 1, 0), p.bay_width, 1.0, 0.0,
              p.A_beam, p.I_beam);
    }
  }
  Structure s;
  s.K = from_triplets(n, tk);
  s.M = from_triplets(n, tm);
  s.C = SparseMat(n, n);
  s.iota = Eigen::MatrixXd::Zero(n, 3);
  for (Eigen::Index i = 0; i < n; i += 3) {
    s.iota(i, 0) = 1.0;
    s.iota(i + 1, 2) = 1.0;
  }
  return s;
}

Eigen::Index frame3d_dof(const Frame3dSpec& spec, int story, int cx, int cy, int local) {
  const Eigen::Index per_floor = static_cast<Eigen::Index>(spec.bays + 1) * (spec.bays_y + 1);
  return 6 * ((story - 1) * per_floor + static_cast<Eigen::Index>(cy) * (spec.bays + 1) + cx) + local;
}

Structure make_frame3d(const Frame3dSpec& p) {
  const char* w = "make_frame3d";
  if (p.bays < 1) throw std::invalid_argument("make_frame3d: bays = " + std::to_string(p.bays));
  if (p.bays_y < 1) throw std::invalid_argument("make_frame3d: bays_y = " + std::to_string(p.bays_y));
  if (p.stories < 1) throw std::invalid_argument("make_frame3d: stories = " + std::to_string(p.stories));
  require_positive(w, "bay_width", p.bay_width);
  require_positive(w, "bay_width_y", p.bay_width_y);
  require_positive(w, "story_height", p.story_height);
  require_positive(w, "E", p.E);
  require_positive(w, "G", p.G);
  require_positive(w, "A_col", p.A_col);
  require_positive(w, "I_col", p.I_col);
  require_positive(w, "J_col", p.J_col);
  require_positive(w, "A_beam", p.A_beam);
  require_positive(w, "I_beam", p.I_beam);
  require_positive(w, "J_beam", p.J_beam);
  require_positive(w, "rho_A", p.rho_A);
  if (!(std::isfinite(p.floor_mass) && p.floor_mass >= 0.0)) {
    throw std::invalid_argument("make_frame3d: floor_mass = " + num(p.floor_mass) + ", must be non-negative");
  }
  const Eigen::Index nodes_per_floor = static_cast<Eigen::Index>(p.bays + 1) * (p.bays_y + 1);
  const Eigen::Index n = 6 * static_cast<Eigen::Index>(p.stories) * nodes_per_floor;
  std::vector<Eigen::Triplet<double>> tk, tm;
  tk.reserve(static_cast<std::size_t>(n) * 72);
  // Element a -> b (dof bases, -1: fixed base); lambda's rows are the local
  // axes (x along the member) in global coordinates, right-handed.
  auto element = [&](Eigen::Index a, Eigen::Index b, double L, const Eigen::Matrix3d& lambda, double A, double I,
                     double J) {
    Eigen::Matrix<double, 12, 12> kl = Eigen::Matrix<double, 12, 12>::Zero();
    const double EA = p.E * A / L, GJ = p.G * J / L;
    kl(0, 0) = kl(6, 6) = EA;
    kl(0, 6) = kl(6, 0) = -EA;
    kl(3, 3) = kl(9, 9) = GJ;
    kl(3, 9) = kl(9, 3) = -GJ;
    const double c = p.E * I / (L * L * L);
    Eigen::Matrix4d kb;
    kb << 12, 6 * L, -12, 6 * L,             //
        6 * L, 4 * L * L, -6 * L, 2 * L * L,  //
        -12, -6 * L, 12, -6 * L,              //
        6 * L, 2 * L * L, -6 * L, 4 * L * L;
    kb *= c;
    // Bending in the local x-y plane (v, rz) and in x-z (w, ry): ry = -dw/dx,
    // so the rotation terms change sign there.
    const std::array<int, 4> xy{1, 5, 7, 11}, xz{2, 4, 8, 10};
    const std::array<double, 4> sxz{1, -1, 1, -1};
    for (int i = 0; i < 4; ++i) {
      for (int j = 0; j < 4; ++j) {
        kl(xy[static_cast<std::size_t>(i)], xy[static_cast<std::size_t>(j)]) += kb(i, j);
        kl(xz[static_cast<std::size_t>(i)], xz[static_cast<std::size_t>(j)]) +=
            sxz[static_cast<std::size_t>(i)] * sxz[static_cast<std::size_t>(j)] * kb(i, j);
      }
    }
    Eigen::Matrix<double, 12, 12> r = Eigen::Matrix<double, 12, 12>::Zero();
    for (int blk = 0; blk < 4; ++blk) r.block<3, 3>(3 * blk, 3 * blk) = lambda;
    const Eigen::Matrix<double, 12, 12> kg = r.transpose() * kl * r;
    const std::array<Eigen::Index, 2> base{a, b};
    for (int i = 0; i < 12; ++i) {
      const Eigen::Index bi = base[static_cast<std::size_t>(i / 6)];
      if (bi < 0) continue;
      for (int j = 0; j < 12; ++j) {
        const Eigen::Index bj = base[static_cast<std::size_t>(j / 6)];
        if (bj < 0) continue;
        if (kg(i, j) != 0.0) tk.emplace_back(bi + i % 6, bj + j % 6, kg(i, j));
      }
    }
    const double me = p.rho_A * L;
    for (Eigen::Index nb : base) {
      if (nb < 0) continue;
      for (int d = 0; d < 3; ++d) tm.emplace_back(nb + d, nb + d, me / 2);
      for (int d = 3; d < 6; ++d) tm.emplace_back(nb + d, nb + d, me * L * L / 78.0);
    }
  };
  Eigen::Matrix3d column, beam_x, beam_y;
  column << 0, 0, 1, 0, 1, 0, -1, 0, 0;
  beam_x = Eigen::Matrix3d::Identity();
  beam_y << 0, 1, 0, -1, 0, 0, 0, 0, 1;
  const double mnode = p.floor_mass / static_cast<double>(nodes_per_floor);
  for (int st = 1; st <= p.stories; ++st) {
    for (int cy = 0; cy <= p.bays_y; ++cy) {
      for (int cx = 0; cx <= p.bays; ++cx) {
        const Eigen::Index top = frame3d_dof(p, st, cx, cy, 0);
        const Eigen::Index bot = st == 1 ? -1 : frame3d_dof(p, st - 1, cx, cy, 0);
        element(bot, top, p.story_height, column, p.A_col, p.I_col, p.J_col);
        for (int d = 0; d < 3; ++d) tm.emplace_back(top + d, top + d, mnode);
        if (cx < p.bays) {
          element(top, frame3d_dof(p, st, cx + 1, cy, 0), p.bay_width, beam_x, p.A_beam, p.I_beam, p.J_beam);
        }
        if (cy < p.bays_y) {
          element(top, frame3d_dof(p, st, cx, cy + 1, 0), p.bay_width_y, beam_y, p.A_beam, p.I_beam, p.J_beam);
        }
      }
    }
  }
  Structure s;
  s.K = from_triplets(n, tk);
  s.M = from_triplets(n, tm);
  s.C = SparseMat(n, n);
  s.iota = Eigen::MatrixXd::Zero(n, 3);
  for (Eigen::Index i = 0; i < n; i += 6)
    for (int d = 0; d < 3; ++d) s.iota(i + d, d) = 1.0;
  return s;
}

Structure make_benchmark_3dof(double floor_mass) {
  require_positive("make_benchmark_3dof", "floor_mass", floor_mass);
  Eigen::Matrix3d k;
  k << 26054883.88, -23133938.88, 5937035.46,  //
      -23133938.88, 32560774.19, -14419970.78,  //
      5937035.46, -14419970.78, 9267275.51;
  Structure s;
  s.K = k.sparseView();
  s.K.makeCompressed();
  s.M = (floor_mass * Eigen::Matrix3d::Identity()).sparseView();
  s.M.makeCompressed();
  s.C = SparseMat(3, 3);
  s.iota = Eigen::MatrixXd::Zero(3, 3);
  s.iota.col(0).setOnes();
  return s;
}

void apply_rayleigh(Structure& s, double f1_hz, double zeta1, double f2_hz, double zeta2) {
  require_positive("apply_rayleigh", "f1", f1_hz);
  require_positive("apply_rayleigh", "f2", f2_hz);
  if (!(std::isfinite(zeta1) && zeta1 >= 0.0)) {
    throw std::invalid_argument("apply_rayleigh: zeta1 = " + num(zeta1));
  }
  if (!(std::isfinite(zeta2) && zeta2 >= 0.0)) {
    throw std::invalid_argument("apply_rayleigh: zeta2 = " + num(zeta2));
  }
  if (f1_hz == f2_hz) {
    throw std::invalid_argument("apply_rayleigh: f1 = f2 = " + num(f1_hz) + " Hz");
  }
  const double w1 = 2 * std::numbers::pi * f1_hz, w2 = 2 * std::numbers::pi * f2_hz;
  // zeta(w) = a0 / (2 w) + a1 w / 2, solved at the two anchors.
  const double det = w2 / w1 - w1 / w2;
  const double a0 = 2.0 * (zeta1 * w2 - zeta2 * w1) / det;
  const double a1 = 2.0 * (zeta2 / w1 - zeta1 / w2) / det;
  s.C = a0 * s.M + a1 * s.K;
  s.C.makeCompressed();
}

Modes modal_analysis(const Structure& s, int max_dofs) {
  if (s.dofs() > max_dofs) {
    throw std::invalid_argument("modal_analysis: model has " + std::to_string(s.dofs()) +
                                " DOFs, dense limit is " + std::to_string(max_dofs));
  }
  const Eigen::MatrixXd k = Eigen::MatrixXd(s.K), m = Eigen::MatrixXd(s.M);
  const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(k, m);
  if (es.info() != Eigen::Success) {
    throw std::invalid_argument("modal_analysis: eigen-decomposition failed");
  }
  Modes md;
  md.omega = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  md.phi = es.eigenvectors();  // normalised so that phi^T M phi = I
  return md;
}

void apply_modal_damping(Structure& s, const std::vector<double>& ratios, int max_dofs) {
  const Eigen::Index n = s.dofs();
  if (ratios.size() != 1 && static_cast<Eigen::Index>(ratios.size()) != n) {
    throw std::invalid_argument("apply_modal_damping: ratios has " +
                                std::to_string(ratios.size()) + " entries, need 1 or " +
                                std::to_string(n));
  }
  for (std::size_t i = 0; i < ratios.size(); ++i) {
    if (!(std::isfinite(ratios[i]) && ratios[i] >= 0.0)) {
      throw std::invalid_argument("apply_modal_damping: ratios[" + std::to_string(i) +
                                  "] = " + num(ratios[i]));
    }
  }
  const Modes md = modal_analysis(s, max_dofs);
  Eigen::VectorXd c(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    c(i) = 2.0 * ratios[ratios.size() == 1 ? 0 : static_cast<std::size_t>(i)] * md.omega(i);
  }
  const Eigen::MatrixXd mphi = Eigen::MatrixXd(s.M) * md.phi;
  const Eigen::MatrixXd cd = mphi * c.asDiagonal() * mphi.transpose();
  s.C = cd.sparseView(0.0, 1e-14);
  s.C.makeCompressed();
}

SparseMat boundary_matrix(const Structure& s) {
  const Eigen::Index n = s.dofs();
  std::vector<Eigen::Triplet<double>> t;
  for (std::size_t f = 0; f < s.interfaces.size(); ++f) {
    const Interface& itf = s.interfaces[f];
    for (std::size_t b = 0; b < itf.dofs.size(); ++b) {
      for (int c = 0; c < 6; ++c) {
        const double v = itf.T(c, static_cast<Eigen::Index>(b));
        if (v != 0.0) t.emplace_back(itf.dofs[b], static_cast<Eigen::Index>(6 * f) + c, v);
      }
    }
  }
  SparseMat bm(n, static_cast<Eigen::Index>(6 * s.interfaces.size()));
  bm.setFromTriplets(t.begin(), t.end());
  bm.makeCompressed();
  return bm;
}

LinearModel to_linear_model(const Structure& s, std::size_t interface) {
  s.validate();
  LinearModel lm;
  lm.M = Eigen::MatrixXd(s.M);
  lm.C = Eigen::MatrixXd(s.C);
  lm.K = Eigen::MatrixXd(s.K);
  lm.iota = s.iota;
  lm.B = Eigen::MatrixXd::Zero(s.dofs(), 6);
  if (interface < s.interfaces.size()) {
    const Interface& itf = s.interfaces[interface];
    for (std::size_t b = 0; b < itf.dofs.size(); ++b) {
      lm.B.row(itf.dofs[b]) += itf.T.col(static_cast<Eigen::Index>(b)).transpose();
    }
  } else if (!s.interfaces.empty() || interface != 0) {
    throw std::invalid_argument("to_linear_model: interface = " + std::to_string(interface) +
                                ", model has " + std::to_string(s.interfaces.size()));
  }
  return lm;
}

}  // namespace marths::numsub
