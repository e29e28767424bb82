// The fair Pinocchio route of scripts/benchmark.py in C++: what a competent Pinocchio user writes to
// evaluate R for many designs of Solo-12 at one stance configuration.
//
// One Model and Data; the stance null space G, J_P G, J_Q G, the rotors' velocity rows (a, e) and
// the configuration q are computed once (by Python, from the same Pinocchio model, and read here).
// Per design: edit the lower leg's inertia (mass scale s), run crba, add each rotor's
// J (a + n e)(a + n e)^T, factor A = G^T H G once (Cholesky) and form R = J_Q X (J_P X)^{-1},
// X = A^{-1} (J_P G)^T.  All matrices are allocated before the loop.
//
//     pinocchio_route URDF INPUT OUTPUT REPEATS
//
// INPUT (doubles, native order): nv, r (null-space dimension), leg joint id, N, then q (nq), G (nv x r),
// JP (3 x r), JQ (3 x r), the two rotors' (a, e) rows (4 x nv), their joint ids' places are in e,
// and X (N x 5: J_hfe, n_hfe, J_kfe, n_kfe, s).  OUTPUT: R (N x 3 x 3), then the REPEATS loop times [s].
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <vector>

using Eigen::MatrixXd;
using Eigen::VectorXd;

int main(int argc, char **argv) {
  if (argc != 5) {
    std::cerr << "usage: pinocchio_route URDF INPUT OUTPUT REPEATS\n";
    return 2;
  }
  pinocchio::Model model;
  pinocchio::urdf::buildModel(argv[1], pinocchio::JointModelFreeFlyer(), model);
  pinocchio::Data data(model);

  std::ifstream in(argv[2], std::ios::binary | std::ios::ate);
  std::vector<double> raw(std::size_t(in.tellg()) / sizeof(double));
  in.seekg(0);
  in.read(reinterpret_cast<char *>(raw.data()), raw.size() * sizeof(double));
  const double *p = raw.data();
  const int nv = int(*p++), r = int(*p++), leg = int(*p++);
  const long N = long(*p++);
  if (nv != model.nv) {
    std::cerr << "nv " << nv << " but the model has " << model.nv << "\n";
    return 2;
  }
  VectorXd q = Eigen::Map<const VectorXd>(p, model.nq); p += model.nq;
  MatrixXd G = Eigen::Map<const MatrixXd>(p, nv, r); p += nv * r;          // column-major as written
  MatrixXd JP = Eigen::Map<const MatrixXd>(p, 3, r); p += 3 * r;
  MatrixXd JQ = Eigen::Map<const MatrixXd>(p, 3, r); p += 3 * r;
  VectorXd a[2], e[2];
  for (int k = 0; k < 2; k++) {
    a[k] = Eigen::Map<const VectorXd>(p, nv); p += nv;
    e[k] = Eigen::Map<const VectorXd>(p, nv); p += nv;
  }
  const double *X = p;
  const pinocchio::Inertia I0 = model.inertias[leg];
  const int repeats = std::atoi(argv[4]);

  std::vector<double> R(N * 9);
  MatrixXd H(nv, nv), A(r, r), HG(nv, r), Xs(r, 3), M3(3, 3), Rk(3, 3);
  VectorXd row(nv);
  Eigen::LLT<MatrixXd> llt(r);
  Eigen::PartialPivLU<MatrixXd> lu(3);
  std::vector<double> times;
  for (int rep = 0; rep < repeats; rep++) {
    auto t0 = std::chrono::steady_clock::now();
    for (long i = 0; i < N; i++) {
      const double *x = X + 5 * i;
      model.inertias[leg] = pinocchio::Inertia(x[4] * I0.mass(), I0.lever(), pinocchio::Symmetric3(Eigen::Matrix3d(x[4] * I0.inertia().matrix())));
      pinocchio::crba(model, data, q);
      H = data.M.selfadjointView<Eigen::Upper>();
      for (int k = 0; k < 2; k++) {
        row = a[k] + x[2 * k + 1] * e[k];
        H.noalias() += x[2 * k] * row * row.transpose();
      }
      HG.noalias() = H * G;
      A.noalias() = G.transpose() * HG;
      llt.compute(A);
      Xs = llt.solve(JP.transpose());
      M3.noalias() = JP * Xs;
      lu.compute(M3);
      Rk.noalias() = JQ * Xs * lu.inverse();
      Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(R.data() + 9 * i) = Rk;
    }
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::ofstream out(argv[3], std::ios::binary);
  out.write(reinterpret_cast<const char *>(R.data()), R.size() * sizeof(double));
  out.write(reinterpret_cast<const char *>(times.data()), times.size() * sizeof(double));
  return 0;
}
