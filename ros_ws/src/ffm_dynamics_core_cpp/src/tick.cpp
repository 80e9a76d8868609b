// SPDX-License-Identifier: Apache-2.0
//
// The tick of ffm_dynamics.core.DynamicsCore in C++ against Pinocchio's C++ API, bound to Python
// with Boost.Python (the library Pinocchio's own bindings use, so that a pinocchio.Model from
// Python is read directly). The stages and their names follow the NumPy reference,
// ffm_dynamics/core/reference.py, and docs/theory.md:
//   coordinated_maps   M, C, Gamma, Gamma_dot           theory.md §Coordinated map Gamma
//   conditioning       SVD of J_oplus, sigma_G, tier    theory.md §Conditioning
//   j_oplus_inverse    exact / damped / frozen inverse  theory.md §Three-tier damped inverse
//   self_motion_ruler  n_hat, k_hat, z_a, z_a_dot       theory.md §Self-motion basis
//   reduced_dynamics   Gamma_ext^-1, M_hat, C_hat       theory.md §Reduced equations of motion
// Frames and units as in the reference: base twist in the base frame, world axes for the CoM,
// LOCAL EE Jacobian; SI units. The SVDs are LAPACK's dgesvd (dgesdd if it fails), the very
// routines the reference calls, reached through SciPy's published function pointers
// (scipy.linalg.cython_lapack): no LAPACK to link, and Eigen's JacobiSVD is about 4x slower on
// the 12 x 13 Gamma.

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <boost/python.hpp>
#include <numpy/arrayobject.h>

#include <Eigen/Core>
#include <Eigen/LU>

#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "pinocchio_compat.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace bp = boost::python;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Matrix3 = Eigen::Matrix3d;
using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

namespace {

// Must equal INVERSE_FLOOR and LU_FLOOR of ffm_dynamics/core/reference.py (a test checks it).
constexpr double kInverseFloor = 1e-9;
constexpr double kLuFloor = 1e-7;
constexpr int kExact = 0, kDamped = 1, kFrozen = 2;

// A new C-ordered float64 NumPy array holding m.
template <typename Derived>
PyObject * matrix_to_numpy(const Eigen::MatrixBase<Derived> & m)
{
  npy_intp dims[2] = {static_cast<npy_intp>(m.rows()), static_cast<npy_intp>(m.cols())};
  PyObject * arr = PyArray_SimpleNew(2, dims, NPY_DOUBLE);
  if (arr == nullptr) {
    bp::throw_error_already_set();
  }
  Eigen::Map<RowMajor>(
    static_cast<double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(arr))), m.rows(),
    m.cols()) = m;
  return arr;
}

template <typename Derived>
PyObject * vector_to_numpy(const Eigen::MatrixBase<Derived> & x)
{
  npy_intp dims[1] = {static_cast<npy_intp>(x.size())};
  PyObject * arr = PyArray_SimpleNew(1, dims, NPY_DOUBLE);
  if (arr == nullptr) {
    bp::throw_error_already_set();
  }
  Eigen::Map<VectorXd>(
    static_cast<double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(arr))), x.size()) = x;
  return arr;
}

void make_read_only(PyObject * arr)
{
  PyArray_CLEARFLAGS(reinterpret_cast<PyArrayObject *>(arr), NPY_ARRAY_WRITEABLE);
}

// The float64 contents of a 1-D array of `size` (the Python side validated it).
Eigen::Map<const VectorXd> read_vector(PyObject * obj, Index size, bp::object & keep)
{
  PyObject * arr = PyArray_FROMANY(obj, NPY_DOUBLE, 1, 1, NPY_ARRAY_IN_ARRAY);
  if (arr == nullptr) {
    bp::throw_error_already_set();
  }
  keep = bp::object(bp::handle<>(arr));
  if (PyArray_SIZE(reinterpret_cast<PyArrayObject *>(arr)) != size) {
    throw std::invalid_argument("state vector of size " + std::to_string(size) + " expected");
  }
  return Eigen::Map<const VectorXd>(
    static_cast<const double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(arr))), size);
}

Matrix3 skew(const Eigen::Vector3d & w)
{
  Matrix3 s;
  s << 0.0, -w(2), w(1), w(2), 0.0, -w(0), -w(1), w(0), 0.0;
  return s;
}

// Owns a new reference; releases it unless handed over with release().
struct Ref
{
  PyObject * p = nullptr;
  Ref() = default;
  explicit Ref(PyObject * q) : p(q) {}
  Ref(const Ref &) = delete;
  Ref & operator=(const Ref &) = delete;
  ~Ref() { Py_XDECREF(p); }
  void reset(PyObject * q)
  {
    Py_XDECREF(p);
    p = q;
  }
  PyObject * get() const { return p; }
};


// LAPACK through scipy.linalg.cython_lapack's capsules (Fortran calling convention).
using Dgesvd = void(char *, char *, int *, int *, double *, int *, double *, double *, int *,
                    double *, int *, double *, int *, int *);
using Dgesdd = void(char *, int *, int *, double *, int *, double *, double *, int *, double *,
                    int *, double *, int *, int *, int *);

void * lapack_pointer(const char * name)
{
  const bp::object capi = bp::import("scipy.linalg.cython_lapack").attr("__pyx_capi__");
  PyObject * capsule = PyDict_GetItemString(capi.ptr(), name);  // borrowed
  if (capsule == nullptr) {
    throw std::runtime_error(std::string("scipy.linalg.cython_lapack has no ") + name);
  }
  void * p = PyCapsule_GetPointer(capsule, PyCapsule_GetName(capsule));
  if (p == nullptr) {
    bp::throw_error_already_set();
  }
  return p;
}

// Singular values (descending) and, if `vectors`, full U and V^T of an m x n matrix, m <= n,
// with the workspace SciPy's dgesvd wrapper uses by default.
class Svd
{
public:
  Svd(Index m, Index n, bool vectors)
  : m_(static_cast<int>(m)), n_(static_cast<int>(n)), vectors_(vectors),
    gesvd_(reinterpret_cast<Dgesvd *>(lapack_pointer("dgesvd"))),
    gesdd_(reinterpret_cast<Dgesdd *>(lapack_pointer("dgesdd")))
  {
    const int k = std::min(m_, n_), l = std::max(m_, n_);
    a_.resize(m, n);
    s_.resize(k);
    u_.resize(vectors ? m : 1, vectors ? m : 1);
    vt_.resize(vectors ? n : 1, vectors ? n : 1);
    work_.resize(std::max({3 * k + l, 5 * k, 1}));
    // dgesdd's own minimum (jobz 'A' or 'N'), for the rare fallback.
    work_dd_.resize(vectors ? 4 * k * k + 6 * k + l : 3 * k + std::max(l, 7 * k));
    iwork_.resize(8 * k);
  }

  template <typename Derived>
  void compute(const Eigen::MatrixBase<Derived> & a)
  {
    a_ = a;
    char job = vectors_ ? 'A' : 'N';
    int lda = m_, ldu = static_cast<int>(u_.rows()), ldvt = static_cast<int>(vt_.rows());
    int lwork = static_cast<int>(work_.size()), info = 0;
    gesvd_(&job, &job, &m_, &n_, a_.data(), &lda, s_.data(), u_.data(), &ldu, vt_.data(), &ldvt,
           work_.data(), &lwork, &info);
    if (info != 0) {
      a_ = a;
      lwork = static_cast<int>(work_dd_.size());
      gesdd_(&job, &m_, &n_, a_.data(), &lda, s_.data(), u_.data(), &ldu, vt_.data(), &ldvt,
             work_dd_.data(), &lwork, iwork_.data(), &info);
      if (info != 0) {
        raise_lin_alg_error(info);
      }
    }
  }

  const VectorXd & s() const { return s_; }
  const MatrixXd & u() const { return u_; }
  const MatrixXd & vt() const { return vt_; }

private:
  // numpy.linalg.LinAlgError, as the reference raises.
  [[noreturn]] static void raise_lin_alg_error(int info)
  {
    const bp::object error = bp::import("numpy.linalg").attr("LinAlgError");
    const std::string message =
      "SVD did not converge (LAPACK info " + std::to_string(info) + ")";
    PyErr_SetString(error.ptr(), message.c_str());
    bp::throw_error_already_set();
    throw std::logic_error(message);  // not reached: throw_error_already_set throws
  }

  int m_, n_;
  bool vectors_;
  Dgesvd * gesvd_;
  Dgesdd * gesdd_;
  MatrixXd a_, u_, vt_;
  VectorXd s_, work_, work_dd_;
  Eigen::VectorXi iwork_;
};

const char * const kFieldNames[] = {
  "sigma_g", "sigma_max", "kappa", "sigma_min_j", "tier", "ticks_in_tier", "sigma_c2",
  "sigma_c3", "lambda_j", "frozen", "freeze_unavailable", "mass", "p_bc", "jbar_v", "v_c",
  "nu_e_oplus", "zeta", "j_oplus", "j_oplus_inv", "gamma", "gamma_dot", "gamma_ext",
  "gamma_ext_dot", "gamma_ext_inv", "m", "c", "m_hat", "c_hat", "m_breve", "c_breve", "c_c",
  "decoupling_residual", "n_hat", "k_hat", "z_a", "mu_k", "ruler_alignment",
  "ee_position_com", "ee_rotation"};
constexpr int kFieldCount = sizeof(kFieldNames) / sizeof(kFieldNames[0]);

class CompiledTick
{
public:
  CompiledTick(const bp::object & model, int ee_frame_id, const bp::object & tiers)
  : model_(bp::extract<const pinocchio::Model &>(model)()),
    data_(model_),
    fid_(static_cast<pinocchio::FrameIndex>(ee_frame_id)),
    nv_(model_.nv),
    n_(model_.nv - 6),
    ne_(model_.nv - 6 == 7 ? model_.nv : 12),
    svd_j_(6, model_.nv - 6, true),
    svd_g_(12, model_.nv, false)
  {
    if (n_ != 6 && n_ != 7) {
      throw std::invalid_argument("an arm of 6 or 7 joints expected");
    }
    if (ee_frame_id < 0 || fid_ >= static_cast<pinocchio::FrameIndex>(model_.nframes)) {
      throw std::invalid_argument("end-effector frame index out of range");
    }
    for (int i = 0; i < 3; ++i) {
      tiers_[i] = bp::object(tiers[i]);
    }
    mass_ = 0.0;
    for (const auto & inertia : model_.inertias) {
      mass_ += inertia.mass();
    }
    for (int i = 0; i < kFieldCount; ++i) {
      keys_[i] = bp::object(bp::handle<>(PyUnicode_InternFromString(kFieldNames[i])));
    }
    npy_intp zero[1] = {0};
    empty_.reset(PyArray_SimpleNew(1, zero, NPY_DOUBLE));
    make_read_only(empty_.get());
    j_e_.setZero(6, nv_);
    dj_e_.setZero(6, nv_);
    gamma_ext_.setZero(ne_, nv_);
    gamma_ext_dot_.setZero(ne_, nv_);
    reset();
  }

  void set_thresholds(double sigma_c2, double sigma_c3, double lambda_j, double hysteresis)
  {
    sigma_c2_ = sigma_c2;
    sigma_c3_ = sigma_c3;
    lambda_j_ = lambda_j;
    hysteresis_ = hysteresis;
  }

  void reset()
  {
    tier_ = -1;
    ticks_in_tier_ = 0;
    has_n_prev_ = false;
    has_freeze_ = false;
    freeze_j_inv_obj_.reset(nullptr);
    freeze_n_obj_.reset(nullptr);
    freeze_k_obj_.reset(nullptr);
    freeze_z_obj_.reset(nullptr);
  }

  // One tick; returns the dict of Tick's fields (the tier as the Python Tier member).
  bp::object step(const bp::object & q_obj, const bp::object & v_obj)
  {
    bp::object q_keep, v_keep;
    const auto q = read_vector(q_obj.ptr(), model_.nq, q_keep);
    const auto v = read_vector(v_obj.ptr(), nv_, v_keep);

    coordinated_maps(q, v);
    conditioning();
    const bool frozen = tier_now_ == kFrozen;
    j_oplus_inverse(frozen);
    double alpha = 1.0;
    if (n_ == 7) {
      alpha = self_motion_ruler(frozen);
    }
    reduced_dynamics(alpha);

    double mu_k = 0.0, zeta = 0.0;
    if (n_ == 7) {
      mu_k = m_hat_(12, 12);
      zeta = gamma_ext_.row(12).dot(v);
    }
    if (tier_now_ == tier_) {
      ++ticks_in_tier_;
    } else {
      tier_ = tier_now_;
      ticks_in_tier_ = 1;
    }
    return fields(frozen, alpha, mu_k, zeta);
  }

  // The part of a tick no implementation avoids, all in C++: the five Pinocchio calls at
  // (q, v) and the two SVDs (of the last tick's J_oplus and Gamma). What `make bench` reports
  // as the compiled floor.
  void unavoidable(const bp::object & q_obj, const bp::object & v_obj)
  {
    bp::object q_keep, v_keep;
    const auto q = read_vector(q_obj.ptr(), model_.nq, q_keep);
    const auto v = read_vector(v_obj.ptr(), nv_, v_keep);
    pinocchio::crba(model_, data_, q);
    pinocchio::computeCoriolisMatrix(model_, data_, q, v);
    pinocchio::computeCentroidalMapTimeVariation(model_, data_, q, v);
    pinocchio::getFrameJacobian(model_, data_, fid_, pinocchio::LOCAL, j_e_);
    pinocchio::getFrameJacobianTimeVariation(model_, data_, fid_, pinocchio::LOCAL, dj_e_);
    svd_j_.compute(gamma_ext_.block(6, 6, 6, n_));
    svd_g_.compute(gamma_ext_.topRows(12));
  }

private:
  // theory.md §Dynamics and §Coordinated map Gamma: the five Pinocchio calls, then Gamma and
  // Gamma_dot from Jcom = Ag[:3] / m and the LOCAL EE Jacobian, R_wb = Jcom[:, :3],
  // R_eb = J_e[:3, :3], Gamma[6:12] = J_e - [R_ec; 0] Jcom, and the transport term of d/dt R_ec.
  template <typename Q, typename V>
  void coordinated_maps(const Q & q, const V & v)
  {
    pinocchio::crba(model_, data_, q);
    mass_matrix_ = data_.M;
    mass_matrix_.triangularView<Eigen::StrictlyLower>() =
      mass_matrix_.transpose().triangularView<Eigen::StrictlyLower>();
    coriolis_ = pinocchio::computeCoriolisMatrix(model_, data_, q, v);
    pinocchio::computeCentroidalMapTimeVariation(model_, data_, q, v);
    j_e_.setZero();
    dj_e_.setZero();
    pinocchio::getFrameJacobian(model_, data_, fid_, pinocchio::LOCAL, j_e_);
    pinocchio::getFrameJacobianTimeVariation(model_, data_, fid_, pinocchio::LOCAL, dj_e_);
    const pinocchio::SE3 & ee = data_.oMf[fid_];
    ee_position_com_ = ee.translation() - data_.com[0];
    ee_rotation_ = ee.rotation();

    const double inv_mass = 1.0 / mass_;
    auto jcom = gamma_ext_.topRows(3);
    jcom = data_.Ag.topRows(3) * inv_mass;
    gamma_ext_dot_.topRows(3) = data_.dAg.topRows(3) * inv_mass;
    gamma_ext_.block(3, 0, 3, nv_).setZero();
    gamma_ext_.block(3, 3, 3, 3).setIdentity();
    gamma_ext_.middleRows(6, 6) = j_e_;
    gamma_ext_dot_.middleRows(6, 6) = dj_e_;
    if (n_ == 7) {
      gamma_ext_.row(12).setZero();
      gamma_ext_dot_.row(12).setZero();
    }
    const Matrix3 r_bw = jcom.leftCols(3).transpose();
    jb0_.noalias() = r_bw * jcom;  // [E, -p_bc^x, Jbar_v]
    jb1_.noalias() = r_bw * gamma_ext_dot_.topRows(3);
    const Matrix3 r_eb = j_e_.topLeftCorner(3, 3);
    r_ec_jcom_.noalias() = r_eb * jb0_;  // R_ec Jcom, R_ec = R_eb R_bw
    gamma_ext_.middleRows(6, 3) -= r_ec_jcom_;
    gamma_ext_dot_.middleRows(6, 3).noalias() -= r_eb * jb1_;
    nu_.noalias() = gamma_ext_.topRows(12) * v;  // [v_c; w_b; nu_e_oplus]
    gamma_ext_dot_.middleRows(6, 3).noalias() += skew(nu_.segment<3>(9)) * r_ec_jcom_;
  }

  int raw_tier(double sigma) const
  {
    if (sigma >= sigma_c2_) {
      return kExact;
    }
    return sigma >= sigma_c3_ ? kDamped : kFrozen;
  }

  // theory.md §Conditioning and the tier choice (with hysteresis, and the damped tier when
  // there is nothing to freeze yet), as ffm_dynamics.core.tiers.select_tier.
  void conditioning()
  {
    svd_j_.compute(gamma_ext_.block(6, 6, 6, n_));
    svd_g_.compute(gamma_ext_.topRows(12));
    const auto & sg = svd_g_.s();
    sigma_g_ = sg(sg.size() - 1);
    sigma_max_ = sg(0);
    const double eps = std::numeric_limits<double>::epsilon();
    const double tiny = std::numeric_limits<double>::min();
    kappa_ = sigma_max_ / std::max({sigma_g_, sigma_max_ * eps, tiny});
    int tier = raw_tier(sigma_g_);
    if (tier_ >= 0 && tier < tier_) {
      tier = std::min(tier_, raw_tier(sigma_g_ - hysteresis_));
    }
    freeze_unavailable_ = tier == kFrozen && !has_freeze_;
    tier_now_ = freeze_unavailable_ ? kDamped : tier;
  }

  // J_oplus^+ = V_r diag(1/s) U^T, each s raised to INVERSE_FLOOR max(s_0, 1).
  void pseudo_inverse()
  {
    const auto & s = svd_j_.s();
    const double s_floor = kInverseFloor * std::max(s(0), 1.0);
    const VectorXd gain = s.cwiseMax(s(s.size() - 1) >= s_floor ? 0.0 : s_floor).cwiseInverse();
    j_pinv_.noalias() =
      svd_j_.vt().topRows(6).transpose() * gain.asDiagonal() * svd_j_.u().transpose();
    has_pinv_ = true;
  }

  // theory.md §Three-tier damped inverse of J_oplus.
  void j_oplus_inverse(bool frozen)
  {
    has_pinv_ = false;
    if (frozen) {
      j_inv_ = freeze_j_inv_;
      lambda_now_ = freeze_lambda_;
      return;
    }
    pseudo_inverse();
    if (tier_now_ == kExact) {
      j_inv_ = j_pinv_;
      lambda_now_ = 0.0;
      return;
    }
    const auto & s = svd_j_.s();
    const double lam2 = lambda_j_ * lambda_j_;
    const VectorXd gain = s.array() / (s.array().square() + lam2);
    j_inv_.noalias() =
      svd_j_.vt().topRows(6).transpose() * gain.asDiagonal() * svd_j_.u().transpose();
    lambda_now_ = lambda_j_;
  }

  // theory.md §Self-motion basis and the ruler row of Gamma_ext_dot; returns alpha.
  double self_motion_ruler(bool frozen)
  {
    n_cur_ = svd_j_.vt().row(6).transpose();
    if (!has_n_prev_) {
      Index i;
      n_cur_.cwiseAbs().maxCoeff(&i);
      if (n_cur_(i) < 0.0) {
        n_cur_ = -n_cur_;
      }
    } else if (n_cur_.dot(n_prev_) < 0.0) {
      n_cur_ = -n_cur_;
    }
    if (frozen) {
      n_hat_ = freeze_n_;
      k_hat_ = freeze_k_;
      z_a_ = freeze_z_;
      gamma_ext_.row(12) = z_a_.transpose();
      return z_a_.tail(7).dot(n_cur_);
    }
    n_hat_ = n_cur_;
    const auto jbar_v = jb0_.rightCols(7);
    k_hat_.setZero(nv_);
    k_hat_.head(3).noalias() = -jbar_v * n_hat_;
    k_hat_.tail(7) = n_hat_;
    // -k_dot = [R_bw dJcom k_hat - Jbar_v (-n_dot); 0; -n_dot], -n_dot = J^+ Jdot_oplus n_hat.
    VectorXd minus_k_dot = VectorXd::Zero(nv_);
    const VectorXd jdot_n = gamma_ext_dot_.block(6, 6, 6, 7) * n_hat_;
    minus_k_dot.tail(7).noalias() = j_pinv_ * jdot_n;
    minus_k_dot.head(3).noalias() = jb1_ * k_hat_;
    minus_k_dot.head(3).noalias() -= jbar_v * minus_k_dot.tail(7);
    const VectorXd mk = mass_matrix_ * k_hat_;
    const VectorXd m_minus_kdot = mass_matrix_ * minus_k_dot;
    const double mu = k_hat_.dot(mk);
    const double k_m_kdot = minus_k_dot.dot(mk);
    z_a_ = mk / mu;
    z_a_.head(3).setZero();
    // z_a_dot = (M k_dot + Mdot k_hat - z_a mu_dot) / mu with Mdot = C + C^T and
    // mu_dot = 2 (k_dot^T M k_hat + k_hat^T C k_hat).
    VectorXd z_num = coriolis_ * k_hat_;
    const double mu_dot = 2.0 * (k_hat_.dot(z_num) - k_m_kdot);
    z_num.noalias() += coriolis_.transpose() * k_hat_;
    z_num -= m_minus_kdot;
    z_num -= z_a_ * mu_dot;
    gamma_ext_dot_.row(12).tail(nv_ - 3) = z_num.tail(nv_ - 3).transpose() / mu;
    gamma_ext_.row(12) = z_a_.transpose();
    return 1.0;
  }

  // Gamma_ext^-1 block-wise near an exact singularity (see reference.structured_inverse).
  void structured_inverse(double alpha)
  {
    if (!has_pinv_) {
      pseudo_inverse();
    }
    inv_.setZero(nv_, ne_);
    inv_.block(3, 3, 3, 3).setIdentity();
    Eigen::Matrix<double, 6, 9> h = Eigen::Matrix<double, 6, 9>::Zero();
    h.leftCols(3) = gamma_ext_.block(6, 3, 6, 3);
    h.rightCols(6) = -Eigen::Matrix<double, 6, 6>::Identity();
    MatrixXd x = -(j_pinv_ * h);
    if (n_ == 7) {
      if (std::abs(alpha) < kInverseFloor) {
        alpha = alpha >= 0.0 ? kInverseFloor : -kInverseFloor;
      }
      const auto z_a = gamma_ext_.row(12);
      const VectorXd p_zeta = n_cur_ / alpha;
      Eigen::RowVectorXd row = z_a.tail(7) * x;
      row.head(3) += z_a.segment(3, 3);
      x -= p_zeta * row;
      inv_.block(6, 12, 7, 1) = p_zeta;
    }
    inv_.block(6, 3, n_, 9) = x;
    const Matrix3 r_bw = gamma_ext_.topLeftCorner(3, 3).transpose();
    const MatrixXd jbar_full = r_bw * gamma_ext_.topRows(3);
    inv_.topRows(3).noalias() = -jbar_full.rightCols(n_) * inv_.bottomRows(n_);
    inv_.topLeftCorner(3, 3) = r_bw;
    inv_.block(0, 3, 3, 3) -= jbar_full.middleCols(3, 3);
  }

  // theory.md §Reduced equations of motion: M_hat = G^-T M G^-1,
  // C_hat = G^-T (C - M G^-1 G_dot) G^-1 with G = Gamma_ext.
  // Gamma_ext^-1 from the n x n LU inverse of D = Gamma_ext[6:, 6:] ([J_oplus; z_q^T]), false
  // if D is exactly singular. Gamma_ext = [[R_wb, A, B], [0, E, 0], [0, C, D]] in row blocks
  // (CoM | base rate | EE and ruler) and column blocks (v_b | w_b | qdot): the first block
  // column is [R_wb; 0; 0] (to round-off for its last rows, exactly for the ruler's, z_a[:3] =
  // 0), so qdot = D^-1 (y_3 - C w_b), w_b = y_2, v_b = R_wb^T (y_1 - A w_b - B qdot): the
  // reference's 13 x 13 LU inverse, without its work on the known blocks.
  bool block_inverse()
  {
    lu_.compute(gamma_ext_.block(6, 6, n_, n_));
    if (!(lu_.matrixLU().diagonal().array() != 0.0).all()) {
      return false;
    }
    inv_.setZero(nv_, ne_);
    auto d_inv = inv_.block(6, 6, n_, n_);
    d_inv = lu_.inverse();
    inv_.block(6, 3, n_, 3).noalias() = -d_inv * gamma_ext_.block(6, 3, n_, 3);
    inv_.block(3, 3, 3, 3).setIdentity();
    const Matrix3 r_bw = gamma_ext_.topLeftCorner(3, 3).transpose();
    const auto b = gamma_ext_.block(0, 6, 3, n_);
    Matrix3 a = gamma_ext_.block(0, 3, 3, 3);
    a.noalias() += b * inv_.block(6, 3, n_, 3);
    inv_.topLeftCorner(3, 3) = r_bw;
    inv_.block(0, 3, 3, 3).noalias() = -r_bw * a;
    inv_.block(0, 6, 3, n_).noalias() = -r_bw * (b * d_inv);
    return inv_.allFinite();
  }

  void reduced_dynamics(double alpha)
  {
    const bool done = sigma_g_ > kLuFloor * sigma_max_ && std::abs(alpha) > kLuFloor &&
      block_inverse();
    if (!done) {
      structured_inverse(alpha);
    }
    m_inv_.noalias() = mass_matrix_ * inv_;
    m_hat_.noalias() = inv_.transpose() * m_inv_;
    work_ = coriolis_;
    work_.noalias() -= m_inv_ * gamma_ext_dot_;
    c_inner_.noalias() = work_ * inv_;
    c_hat_.noalias() = inv_.transpose() * c_inner_;
    double off = 0.0;
    for (Index j = 0; j < ne_; ++j) {
      for (Index i = 0; i < ne_; ++i) {
        const int bi = i < 3 ? 0 : (i < 12 ? 1 : 2);
        const int bj = j < 3 ? 0 : (j < 12 ? 1 : 2);
        if (bi != bj) {
          off = std::max(off, std::abs(m_hat_(i, j)));
        }
      }
    }
    residual_ = off / m_hat_.cwiseAbs().maxCoeff();
  }

  void put(bp::dict & d, int i, PyObject * value)
  {
    if (value == nullptr) {
      bp::throw_error_already_set();
    }
    const int rc = PyDict_SetItem(d.ptr(), keys_[i].ptr(), value);
    Py_DECREF(value);
    if (rc != 0) {
      bp::throw_error_already_set();
    }
  }

  void put_shared(bp::dict & d, int i, PyObject * value)
  {
    Py_INCREF(value);
    put(d, i, value);
  }

  bp::object fields(bool frozen, double alpha, double mu_k, double zeta)
  {
    bp::dict d;
    int i = 0;
    put(d, i++, PyFloat_FromDouble(sigma_g_));
    put(d, i++, PyFloat_FromDouble(sigma_max_));
    put(d, i++, PyFloat_FromDouble(kappa_));
    const auto & s = svd_j_.s();
    put(d, i++, PyFloat_FromDouble(s(s.size() - 1)));
    put_shared(d, i++, tiers_[tier_now_].ptr());
    put(d, i++, PyLong_FromLong(ticks_in_tier_));
    put(d, i++, PyFloat_FromDouble(sigma_c2_));
    put(d, i++, PyFloat_FromDouble(sigma_c3_));
    put(d, i++, PyFloat_FromDouble(lambda_now_));
    put_shared(d, i++, frozen ? Py_True : Py_False);
    put_shared(d, i++, freeze_unavailable_ ? Py_True : Py_False);
    put(d, i++, PyFloat_FromDouble(mass_));
    // -p_bc^x = [[0, z, -y], [-z, 0, x], [y, -x, 0]] is columns 3:6 of R_bw Jcom.
    const Eigen::Vector3d p_bc(jb0_(1, 5), jb0_(2, 3), jb0_(0, 4));
    put(d, i++, vector_to_numpy(p_bc));
    put(d, i++, matrix_to_numpy(jb0_.rightCols(n_)));
    put(d, i++, vector_to_numpy(nu_.head(3)));
    put(d, i++, vector_to_numpy(nu_.tail(6)));
    put(d, i++, PyFloat_FromDouble(zeta));
    put(d, i++, matrix_to_numpy(gamma_ext_.block(6, 6, 6, n_)));
    // The inverse, and for n = 7 the basis, of a frozen tick are those it froze, as objects.
    if (frozen) {
      put_shared(d, i++, freeze_j_inv_obj_.get());
    } else {
      // The dict takes the new array's reference; remember_inverse takes one of its own.
      PyObject * j_inv = matrix_to_numpy(j_inv_);
      remember_inverse(j_inv);
      put(d, i++, j_inv);
    }
    put(d, i++, matrix_to_numpy(gamma_ext_.topRows(12)));
    put(d, i++, matrix_to_numpy(gamma_ext_dot_.topRows(12)));
    put(d, i++, matrix_to_numpy(gamma_ext_));
    put(d, i++, matrix_to_numpy(gamma_ext_dot_));
    put(d, i++, matrix_to_numpy(inv_));
    put(d, i++, matrix_to_numpy(mass_matrix_));
    put(d, i++, matrix_to_numpy(coriolis_));
    put(d, i++, matrix_to_numpy(m_hat_));
    put(d, i++, matrix_to_numpy(c_hat_));
    put(d, i++, matrix_to_numpy(m_hat_.block(3, 3, 9, 9)));
    put(d, i++, matrix_to_numpy(c_hat_.block(3, 3, 9, 9)));
    put(d, i++, matrix_to_numpy(c_hat_.block(3, 0, 9, 3)));
    put(d, i++, PyFloat_FromDouble(residual_));
    if (n_ == 6) {
      for (int k = 0; k < 3; ++k) {
        put_shared(d, i++, empty_.get());
      }
    } else if (frozen) {
      put_shared(d, i++, freeze_n_obj_.get());
      put_shared(d, i++, freeze_k_obj_.get());
      put_shared(d, i++, freeze_z_obj_.get());
      n_prev_ = freeze_n_;
      has_n_prev_ = true;
    } else {
      PyObject * arrays[3] = {
        vector_to_numpy(n_hat_), vector_to_numpy(k_hat_), vector_to_numpy(z_a_)};
      remember_basis(arrays);  // its own references: the dict takes the new arrays'
      for (PyObject * arr : arrays) {
        put(d, i++, arr);
      }
      n_prev_ = n_hat_;
      has_n_prev_ = true;
    }
    put(d, i++, PyFloat_FromDouble(mu_k));
    put(d, i++, PyFloat_FromDouble(alpha));
    put(d, i++, vector_to_numpy(ee_position_com_));
    put(d, i++, matrix_to_numpy(ee_rotation_));
    if (!frozen && !freeze_unavailable_) {
      has_freeze_ = true;
    }
    return d;
  }

  // The inverse a later frozen tick reuses: kept (read-only) unless this tick may not freeze.
  void remember_inverse(PyObject * j_inv)
  {
    if (freeze_unavailable_) {
      return;
    }
    make_read_only(j_inv);
    Py_INCREF(j_inv);
    freeze_j_inv_obj_.reset(j_inv);
    freeze_j_inv_ = j_inv_;
    freeze_lambda_ = lambda_now_;
  }

  void remember_basis(PyObject * const arrays[3])
  {
    if (freeze_unavailable_) {
      return;
    }
    Ref * objs[3] = {&freeze_n_obj_, &freeze_k_obj_, &freeze_z_obj_};
    for (int k = 0; k < 3; ++k) {
      make_read_only(arrays[k]);
      Py_INCREF(arrays[k]);
      objs[k]->reset(arrays[k]);
    }
    freeze_n_ = n_hat_;
    freeze_k_ = k_hat_;
    freeze_z_ = z_a_;
  }

  pinocchio::Model model_;
  pinocchio::Data data_;
  pinocchio::FrameIndex fid_;
  Index nv_, n_, ne_;
  Svd svd_j_, svd_g_;
  double mass_;
  bp::object tiers_[3];
  bp::object keys_[kFieldCount];
  Ref empty_;

  double sigma_c2_ = 0.0, sigma_c3_ = 0.0, lambda_j_ = 1.0, hysteresis_ = 0.0;
  int tier_ = -1, ticks_in_tier_ = 0, tier_now_ = kExact;
  bool freeze_unavailable_ = false, has_pinv_ = false, has_n_prev_ = false;
  bool has_freeze_ = false;

  MatrixXd mass_matrix_, coriolis_, j_e_, dj_e_, gamma_ext_, gamma_ext_dot_, jb0_, jb1_;
  MatrixXd r_ec_jcom_, j_pinv_, j_inv_, inv_, m_inv_, m_hat_, c_hat_, work_, c_inner_;
  VectorXd nu_, n_cur_, n_hat_, k_hat_, z_a_, n_prev_;
  Eigen::Vector3d ee_position_com_;
  Matrix3 ee_rotation_;
  Eigen::PartialPivLU<MatrixXd> lu_;
  double sigma_g_ = 0.0, sigma_max_ = 0.0, kappa_ = 0.0, lambda_now_ = 0.0, residual_ = 0.0;

  MatrixXd freeze_j_inv_;
  double freeze_lambda_ = 0.0;
  VectorXd freeze_n_, freeze_k_, freeze_z_;
  Ref freeze_j_inv_obj_, freeze_n_obj_, freeze_k_obj_, freeze_z_obj_;
};

void * import_numpy()
{
  import_array();
  return nullptr;
}

}  // namespace

BOOST_PYTHON_MODULE(ffm_dynamics_core_cpp)
{
  import_numpy();
  bp::scope().attr("INVERSE_FLOOR") = kInverseFloor;
  bp::scope().attr("LU_FLOOR") = kLuFloor;
  bp::class_<CompiledTick, boost::noncopyable>(
    "CompiledTick",
    "The tick of DynamicsCore for one pinocchio.Model (copied), EE frame index and the Tier "
    "members (EXACT, DAMPED, FROZEN).",
    bp::init<bp::object, int, bp::object>(bp::args("self", "model", "ee_frame_id", "tiers")))
    .def("set_thresholds", &CompiledTick::set_thresholds,
         bp::args("self", "sigma_c2", "sigma_c3", "lambda_j", "hysteresis"),
         "The validated tier parameters in force from the next tick.")
    .def("reset", &CompiledTick::reset, bp::args("self"), "Forget the history.")
    .def("step", &CompiledTick::step, bp::args("self", "q", "v"),
         "One tick at validated float64 q (7+n), v (6+n): the dict of Tick's fields.")
    .def("unavoidable", &CompiledTick::unavoidable, bp::args("self", "q", "v"),
         "Only the five Pinocchio calls and the two SVDs of a tick (the bench's compiled "
         "floor); changes no state a tick reads.");
}
