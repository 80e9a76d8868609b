// SPDX-License-Identifier: Apache-2.0
//
// The tick of ffm_dynamics.core.DynamicsCore in C++ against Pinocchio's C++ API, bound to Python
// with Boost.Python (the library Pinocchio's own bindings use, so that a pinocchio.Model from
// Python is read directly). The stages and their names follow the NumPy reference,
// ffm_dynamics/core/reference.py, and docs/theory.md:
//   coordinated_maps   M, C, Gamma, Gamma_dot (m EEs)   theory.md §Coordinated map Gamma
//   conditioning       SVD of J_oplus, sigma_G, tier    theory.md §Conditioning
//   ee_conditioning    per-EE block and held sigma_min  theory.md §Conditioning
//   j_oplus_inverse    exact / damped / frozen inverse  theory.md §Three-tier damped inverse
//   self_motion_ruler  N_hat, K_hat, Z_a, Z_a_dot       theory.md §Self-motion basis
//   reduced_dynamics   Gamma_ext^-1, M_hat, C_hat       theory.md §Reduced equations of motion
// Frames and units as in the reference: base twist in the base frame, world axes for the CoM,
// LOCAL EE Jacobian; SI units. The SVDs are LAPACK's dgesvd (dgesdd if it fails), the very
// routines the reference calls, reached through SciPy's published function pointers
// (scipy.linalg.cython_lapack): no LAPACK to link, and Eigen's JacobiSVD is about 4x slower on
// the 12 x 13 Gamma. The larger matrix products go to the BLAS under that LAPACK the same way
// (products.hpp).

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <boost/python.hpp>
#include <numpy/arrayobject.h>

#include <Eigen/Core>
#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>

#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "cdr_reader.hpp"
#include "cdr_writer.hpp"
#include "pinocchio_compat.hpp"
#include "products.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace bp = boost::python;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Matrix3 = Eigen::Matrix3d;
// The argument types of the algorithms Pinocchio's library instantiates
// (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION): passed these, the calls link to its code instead
// of instantiating each algorithm here again, for every argument type, at every build.
using VectorRef = Eigen::Ref<const VectorXd>;
using Matrix6x = pinocchio::Data::Matrix6x;
using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ffm_blas::Op;
constexpr Op kN = Op::kPlain, kT = Op::kTransposed;

namespace {

// Must equal INVERSE_FLOOR and LU_FLOOR of ffm_dynamics/core/reference.py (a test checks it).
constexpr double kInverseFloor = 1e-9;
constexpr double kLuFloor = 1e-7;
constexpr int kExact = 0, kDamped = 1, kFrozen = 2;
// Must equal MAX_ABS_VALUE * MAX_ABS_VALUE and _UNIT_NORM2_SLACK of ffm_dynamics/core/state.py
// (a test checks it): the limits of validate_state that step_if_valid's check stays within.
constexpr double kMaxSquared = 1e100 * 1e100;
constexpr double kUnitNorm2Slack = 4.0 * std::numeric_limits<double>::epsilon();

// A new C-ordered float64 NumPy array holding m. A symmetric m is copied as it is stored:
// its column-major storage is the row-major storage of m^T = m.
template <typename Derived>
PyObject * matrix_to_numpy(const Eigen::MatrixBase<Derived> & m, bool symmetric = false)
{
  npy_intp dims[2] = {static_cast<npy_intp>(m.rows()), static_cast<npy_intp>(m.cols())};
  PyObject * arr = PyArray_SimpleNew(2, dims, NPY_DOUBLE);
  if (arr == nullptr) {
    bp::throw_error_already_set();
  }
  double * out = static_cast<double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(arr)));
  if (symmetric) {
    Eigen::Map<MatrixXd>(out, m.rows(), m.cols()) = m;
  } else {
    Eigen::Map<RowMajor>(out, m.rows(), m.cols()) = m;
  }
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

// A view of rows x cols of the 2-D array `base` from (row, col), which it keeps alive.
PyObject * view_of(PyObject * base, Index row, Index col, Index rows, Index cols)
{
  auto * b = reinterpret_cast<PyArrayObject *>(base);
  npy_intp dims[2] = {static_cast<npy_intp>(rows), static_cast<npy_intp>(cols)};
  npy_intp * strides = PyArray_STRIDES(b);
  char * data = PyArray_BYTES(b) + row * strides[0] + col * strides[1];
  PyArray_Descr * descr = PyArray_DESCR(b);
  Py_INCREF(descr);  // stolen by PyArray_NewFromDescr
  PyObject * arr = PyArray_NewFromDescr(&PyArray_Type, descr, 2, dims, strides, data,
                                        NPY_ARRAY_ALIGNED | NPY_ARRAY_WRITEABLE, nullptr);
  if (arr == nullptr) {
    bp::throw_error_already_set();
  }
  Py_INCREF(base);  // stolen by PyArray_SetBaseObject
  if (PyArray_SetBaseObject(reinterpret_cast<PyArrayObject *>(arr), base) != 0) {
    Py_DECREF(arr);
    bp::throw_error_already_set();
  }
  return arr;
}

void make_read_only(PyObject * arr)
{
  PyArray_CLEARFLAGS(reinterpret_cast<PyArrayObject *>(arr), NPY_ARRAY_WRITEABLE);
}

// Whether obj is a NumPy float64 vector of `size`, aligned, native and contiguous: an array
// validate_state would return as it is.
bool plain_vector(PyObject * obj, Index size)
{
  if (!PyArray_CheckExact(obj)) {
    return false;
  }
  auto * arr = reinterpret_cast<PyArrayObject *>(obj);
  return PyArray_TYPE(arr) == NPY_DOUBLE && PyArray_NDIM(arr) == 1 &&
         PyArray_DIM(arr, 0) == size && PyArray_ISCARRAY_RO(arr) && PyArray_ISNOTSWAPPED(arr);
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


// LAPACK and BLAS through scipy.linalg.cython_lapack's and cython_blas's capsules (Fortran
// calling convention).
using Dgesvd = void(char *, char *, int *, int *, double *, int *, double *, double *, int *,
                    double *, int *, double *, int *, int *);
using Dgesdd = void(char *, int *, int *, double *, int *, double *, double *, int *, double *,
                    int *, double *, int *, int *, int *);

void * scipy_pointer(const char * module, const char * name)
{
  const bp::object capi = bp::import(module).attr("__pyx_capi__");
  PyObject * capsule = PyDict_GetItemString(capi.ptr(), name);  // borrowed
  if (capsule == nullptr) {
    throw std::runtime_error(std::string(module) + " has no " + name);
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
    gesvd_(reinterpret_cast<Dgesvd *>(scipy_pointer("scipy.linalg.cython_lapack", "dgesvd"))),
    gesdd_(reinterpret_cast<Dgesdd *>(scipy_pointer("scipy.linalg.cython_lapack", "dgesdd")))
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
  "nu_e_oplus", "j_oplus", "j_oplus_inv", "gamma", "gamma_dot", "gamma_ext",
  "gamma_ext_dot", "gamma_ext_inv", "m", "c", "m_hat", "c_hat", "m_breve", "c_breve", "c_c",
  "decoupling_residual", "ruler_alignment", "ee_frames", "r", "ee_positions_com",
  "ee_rotations", "ee_sigma_block", "ee_sigma_held", "limiting_ee", "n_basis", "k_basis",
  "z_basis", "mu_k_matrix", "zetas", "ruler_sigma_min"};
constexpr int kFieldCount = sizeof(kFieldNames) / sizeof(kFieldNames[0]);

// The EE frame indices: one int, or a sequence of them.
std::vector<pinocchio::FrameIndex> frame_ids(const bp::object & ids, int nframes)
{
  std::vector<long> raw;
  bp::extract<long> one(ids);
  if (one.check()) {
    raw.push_back(one());
  } else {
    const long count = bp::len(ids);
    for (long i = 0; i < count; ++i) {
      raw.push_back(bp::extract<long>(ids[i])());
    }
  }
  if (raw.empty()) {
    throw std::invalid_argument("at least one end-effector frame expected");
  }
  std::vector<pinocchio::FrameIndex> out;
  for (const long id : raw) {
    if (id < 0 || id >= nframes) {
      throw std::invalid_argument("end-effector frame index out of range");
    }
    out.push_back(static_cast<pinocchio::FrameIndex>(id));
  }
  return out;
}

class CompiledTick
{
public:
  CompiledTick(const bp::object & model, const bp::object & ee_frame_ids, const bp::object & tiers)
  : model_(bp::extract<const pinocchio::Model &>(model)()),
    data_(model_),
    fids_(frame_ids(ee_frame_ids, model_.nframes)),
    nv_(model_.nv),
    n_(model_.nv - 6),
    m_(static_cast<Index>(fids_.size())),
    g_(6 + 6 * m_),
    r_(model_.nv - 6 - 6 * m_),
    svd_j_(6 * m_, std::max<Index>(model_.nv - 6, 1), true),
    svd_g_(6 + 6 * m_, model_.nv, false),
    svd_block_(6, std::max<Index>(model_.nv - 6, 1), false),
    svd_others_(std::max<Index>(6 * m_ - 6, 1), std::max<Index>(model_.nv - 6, 1), true),
    svd_held_(6, std::max<Index>(model_.nv - 6 * m_, 6), false),
    svd_r_(std::max<Index>(r_, 1), std::max<Index>(r_, 1), true),
    product_(scipy_pointer("scipy.linalg.cython_blas", "dgemm"))
  {
    if (r_ < 0) {
      throw std::invalid_argument(
        std::to_string(m_) + " end effector(s) need at least " + std::to_string(6 * m_) +
        " arm joints; the model has n = " + std::to_string(n_) + " (r = n - 6 m = " +
        std::to_string(r_) + " < 0)");
    }
    for (Index i = 0; i < m_; ++i) {
      for (Index k = 0; k < i; ++k) {
        if (fids_[i] == fids_[k]) {
          throw std::invalid_argument("end-effector frame " + model_.frames[fids_[i]].name +
                                      " given twice");
        }
      }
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
      fields_template_[keys_[i]] = bp::object();
    }
    bp::list names;
    for (const auto fid : fids_) {
      names.append(model_.frames[fid].name);
    }
    ee_frames_ = bp::tuple(names);
    j_e_.setZero(6, nv_);
    dj_e_.setZero(6, nv_);
    gamma_ext_.setZero(nv_, nv_);
    gamma_ext_dot_.setZero(nv_, nv_);
    positions_.setZero(m_, 3);
    rotations_.resize(m_);
    block_.setZero(m_);
    held_.setZero(m_);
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
    for (auto & obj : freeze_objs_) {
      obj.reset(nullptr);
    }
  }

  // The stages of one tick at (q, v) and the tier's count advanced, as both step and step_cdr
  // run them; whether the tick is frozen.
  bool run_stages(const VectorRef & q, const VectorRef & v)
  {
    coordinated_maps(q, v);
    conditioning();
    ee_conditioning();
    const bool frozen = tier_now_ == kFrozen;
    j_oplus_inverse(frozen);
    alpha_sigma_ = alignment_ = 1.0;
    if (r_ > 0) {
      self_motion_ruler(frozen);
    }
    reduced_dynamics();

    if (r_ > 0) {
      zetas_.noalias() = gamma_ext_.bottomRows(r_) * v;
    } else {
      zetas_.resize(0);
    }
    if (tier_now_ == tier_) {
      ++ticks_in_tier_;
    } else {
      tier_ = tier_now_;
      ticks_in_tier_ = 1;
    }
    return frozen;
  }

  // One tick; returns the dict of Tick's fields (the tier as the Python Tier member).
  bp::object step(const bp::object & q_obj, const bp::object & v_obj)
  {
    bp::object q_keep, v_keep;
    const auto q = read_vector(q_obj.ptr(), model_.nq, q_keep);
    const auto v = read_vector(v_obj.ptr(), nv_, v_keep);

    const bool frozen = run_stages(q, v);
    keep_history(frozen);
    return fields(frozen);
  }

  // Whether validate_state(q, v) would return q and v unchanged, by a check inside its
  // limits: float64 vectors of the model's sizes, |(q, v)|^2 within half of MAX_ABS_VALUE^2
  // (where the rounding of this sum and NumPy's cannot disagree) and the quaternion's
  // squared norm within half the slack of 1 (a disagreement there would move nothing but
  // rounding: the reason of the slack). False sends the caller to validate_state.
  bool valid_as_is(const bp::object & q_obj, const bp::object & v_obj) const
  {
    if (!plain_vector(q_obj.ptr(), model_.nq) || !plain_vector(v_obj.ptr(), nv_)) {
      return false;
    }
    const Eigen::Map<const VectorXd> q(
      static_cast<const double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(q_obj.ptr()))),
      model_.nq);
    const Eigen::Map<const VectorXd> v(
      static_cast<const double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(v_obj.ptr()))),
      nv_);
    return within_limits(q, v);
  }

  // valid_as_is's check of the values.
  template <typename Q, typename V>
  static bool within_limits(const Q & q, const V & v)
  {
    const double squared = q.squaredNorm() + v.squaredNorm();
    const double unit = q.template segment<4>(3).squaredNorm() - 1.0;
    return squared <= 0.5 * kMaxSquared && std::abs(unit) <= 0.5 * kUnitNorm2Slack;
  }

  // step() when valid_as_is(q, v), else None.
  bp::object step_if_valid(const bp::object & q_obj, const bp::object & v_obj)
  {
    return valid_as_is(q_obj, v_obj) ? step(q_obj, v_obj) : bp::object();
  }

  // The part of a tick no implementation avoids, all in C++: the Pinocchio calls at (q, v)
  // and the SVDs a tick needs, of the last tick's matrices: J_oplus and Gamma; for m > 1 each
  // EE's block, the other EEs' rows and the held product (ee_conditioning); for r > 1 the
  // r x r one of the continuity rule, of N_hat^T N_prev (the identity before a tick had a
  // basis to continue), and in the frozen tier alpha's too. What `make bench` reports as the
  // compiled floor; it rewrites only what a tick rewrites before reading it.
  void unavoidable(const bp::object & q_obj, const bp::object & v_obj)
  {
    bp::object q_keep, v_keep;
    const VectorRef q = read_vector(q_obj.ptr(), model_.nq, q_keep);
    const VectorRef v = read_vector(v_obj.ptr(), nv_, v_keep);
    pinocchio::crba(model_, data_, q);
    pinocchio::computeCoriolisMatrix(model_, data_, q, v);
    pinocchio::computeCentroidalMapTimeVariation(model_, data_, q, v);
    for (const auto fid : fids_) {
      pinocchio::getFrameJacobian(model_, data_, fid, pinocchio::LOCAL, j_e_);
      pinocchio::getFrameJacobianTimeVariation(model_, data_, fid, pinocchio::LOCAL, dj_e_);
    }
    svd_j_.compute(gamma_ext_.block(6, 6, 6 * m_, n_));
    svd_g_.compute(gamma_ext_.topRows(g_));
    if (m_ > 1) {
      ee_conditioning();
    }
    if (r_ > 1) {
      svd_r_.compute(cross_.rows() == r_ ? cross_ : alpha_);
      if (tier_ == kFrozen) {
        svd_r_.compute(alpha_);
      }
    }
  }

  // ---- The outputs as CDR bytes (ffm_dynamics.core.DynamicsCore.step_cdr) ----
  // A tick whose outputs are the bytes of ffm_dynamics/runtime/cdr_out.py's OutputWriter for
  // the Tick that step() would return, written from the members (cdr_writer.hpp): no Python
  // object per tick but the bytes; the Tick's fields only when asked for, after the tick.

  // Conditioning's and SelfMotion's frame_id (the base frame) and SelfMotion's joint_names
  // (n of them, in model order); the layouts are made anew on the next step_cdr.
  void set_output_names(const std::string & base_frame, const bp::object & joint_names)
  {
    std::vector<std::string> names;
    const long count = bp::len(joint_names);
    for (long i = 0; i < count; ++i) {
      names.push_back(bp::extract<std::string>(joint_names[i])());
    }
    if (count != n_) {
      throw std::invalid_argument(std::to_string(n_) + " joint names expected, got " +
                                  std::to_string(count));
    }
    base_frame_ = base_frame;
    joint_names_ = names;
    outputs_laid_out_ = false;
    world_frame_laid_out_ = false;
  }

  // One tick at validated float64 q (7+n), v (6+n), as step(); returns (conditioning,
  // self_motion, reduced_dynamics or None unless `reduced`, the Tier member, sigma_g), the
  // outputs stamped `stamp_ns` [ns] and ReducedDynamics in `world_frame`.
  bp::object step_cdr(const bp::object & q_obj, const bp::object & v_obj, long long stamp_ns,
                      const std::string & world_frame, bool reduced)
  {
    require_output_names();
    bp::object q_keep, v_keep;
    const auto q = read_vector(q_obj.ptr(), model_.nq, q_keep);
    const auto v = read_vector(v_obj.ptr(), nv_, v_keep);
    return tick_cdr(q, v, stamp_ns, world_frame, reduced);
  }

  // step_cdr() at q = (q_base (7), q_arm (n)), v = (v_base (6), v_arm (n)), put together here
  // rather than by two concatenations in Python, when the four are float64 vectors of those
  // sizes and valid_as_is would pass q and v; else None (the caller then validates their
  // concatenation).
  bp::object step_cdr_parts_if_valid(const bp::object & q_base, const bp::object & v_base,
                                     const bp::object & q_arm, const bp::object & v_arm,
                                     long long stamp_ns, const std::string & world_frame,
                                     bool reduced)
  {
    require_output_names();
    if (!plain_vector(q_base.ptr(), 7) || !plain_vector(v_base.ptr(), 6) ||
        !plain_vector(q_arm.ptr(), n_) || !plain_vector(v_arm.ptr(), n_))
    {
      return bp::object();
    }
    const auto data = [](const bp::object & obj) {
      return static_cast<const double *>(
        PyArray_DATA(reinterpret_cast<PyArrayObject *>(obj.ptr())));
    };
    q_parts_.resize(model_.nq);
    v_parts_.resize(nv_);
    q_parts_.head<7>() = Eigen::Map<const Eigen::Matrix<double, 7, 1>>(data(q_base));
    q_parts_.tail(n_) = Eigen::Map<const VectorXd>(data(q_arm), n_);
    v_parts_.head<6>() = Eigen::Map<const Eigen::Matrix<double, 6, 1>>(data(v_base));
    v_parts_.tail(n_) = Eigen::Map<const VectorXd>(data(v_arm), n_);
    if (!within_limits(q_parts_, v_parts_)) {
      return bp::object();
    }
    return tick_cdr(q_parts_, v_parts_, stamp_ns, world_frame, reduced);
  }

  // The body of step_cdr at validated q, v.
  template <typename Q, typename V>
  bp::object tick_cdr(const Q & q, const V & v, long long stamp_ns,
                      const std::string & world_frame, bool reduced)
  {
    const bool frozen = run_stages(q, v);

    if (!outputs_laid_out_) {
      lay_out_outputs();
    }
    const bp::object conditioning_bytes = write_conditioning(stamp_ns);
    const bp::object self_motion_bytes = write_self_motion(stamp_ns, frozen);
    bp::object reduced_bytes;
    if (reduced) {
      if (!world_frame_laid_out_ || world_frame != world_frame_) {
        lay_out_reduced(world_frame);
      }
      reduced_bytes = write_reduced(stamp_ns, q, v);
    }
    keep_history(frozen);
    return bp::make_tuple(conditioning_bytes, self_motion_bytes, reduced_bytes,
                          tiers_[tier_now_], sigma_g_);
  }

  // step_cdr() when valid_as_is(q, v), else None.
  bp::object step_cdr_if_valid(const bp::object & q_obj, const bp::object & v_obj,
                               long long stamp_ns, const std::string & world_frame, bool reduced)
  {
    return valid_as_is(q_obj, v_obj) ? step_cdr(q_obj, v_obj, stamp_ns, world_frame, reduced)
                                     : bp::object();
  }

  // The dict of the Tick of the last step_cdr, as step() would have returned it. Only right
  // after that step_cdr succeeded (no reset, step or failed step since: the caller keeps to
  // that), whose keep_history() kept the history.
  bp::object last_tick_fields()
  {
    return fields(tier_now_ == kFrozen);
  }

private:
  // The CDR outputs carry the names set_output_names gives: none may be written before it.
  void require_output_names() const
  {
    if (joint_names_.size() != static_cast<std::size_t>(n_)) {
      throw std::logic_error("set_output_names before step_cdr");
    }
  }

  // What a tick keeps for the next ones, step's and step_cdr's alike: the inverse and the
  // basis a later frozen tick reuses (their arrays are those fields() hands to the Tick of
  // this one, or made by frozen_objects() when a frozen Tick needs them and this tick made
  // none), and the basis the next one continues.
  void keep_history(bool frozen)
  {
    if (!frozen && !freeze_unavailable_) {
      freeze_j_inv_obj_.reset(nullptr);
      freeze_j_inv_ = j_inv_;
      freeze_lambda_ = lambda_now_;
      if (r_ > 0) {
        for (auto & obj : freeze_objs_) {
          obj.reset(nullptr);
        }
        freeze_n_ = n_basis_;
        freeze_k_ = k_basis_;
        freeze_z_ = z_basis_;
      }
      has_freeze_ = true;
    }
    if (r_ > 0) {
      n_prev_ = frozen ? freeze_n_ : n_basis_;
      has_n_prev_ = true;
    }
  }

  // The read-only arrays of the kept inverse and basis, which fields() hands to a frozen Tick,
  // made from them when keep_history() kept them.
  void frozen_objects()
  {
    if (!has_freeze_) {
      return;
    }
    if (freeze_j_inv_obj_.get() == nullptr) {
      PyObject * j_inv = matrix_to_numpy(freeze_j_inv_);
      make_read_only(j_inv);
      freeze_j_inv_obj_.reset(j_inv);
    }
    if (r_ > 0 && freeze_objs_[0].get() == nullptr) {
      const MatrixXd * kept[3] = {&freeze_n_, &freeze_k_, &freeze_z_};
      for (int k = 0; k < 3; ++k) {
        PyObject * arr = matrix_to_numpy(*kept[k]);
        make_read_only(arr);
        freeze_objs_[k].reset(arr);
      }
    }
  }

  void lay_out_outputs()
  {
    // Conditioning: header, sigma_g, sigma_max, kappa, sigma_min_j, tier, lambda_j, sigma_c2,
    // sigma_c3, ticks_in_tier, ee_frames, ee_sigma_block, ee_sigma_held, limiting_ee.
    ffm_cdr::Layout c;
    c_at_.stamp = c.header(base_frame_);
    for (auto & offset : c_at_.values) {
      offset = c.reserve(8);
    }
    c_at_.tier = c.reserve(1);
    for (auto & offset : c_at_.after_tier) {
      offset = c.reserve(8);
    }
    c_at_.ticks = c.reserve(4);
    std::vector<std::string> ee_names;
    for (const auto fid : fids_) {
      ee_names.push_back(model_.frames[fid].name);
    }
    c.strings(ee_names);
    c_at_.block = c.sequence(static_cast<std::size_t>(m_));
    c_at_.held = c.sequence(static_cast<std::size_t>(m_));
    c_at_.limiting = c.reserve(4);
    conditioning_out_ = c;
    // SelfMotion: header, joint_names, r, n_hat, k_hat, z_a, mu_k, zeta, frozen,
    // ruler_alignment (sigma_min(Z_a^T K_hat(q))).
    ffm_cdr::Layout s;
    s_at_.stamp = s.header(base_frame_);
    s.strings(joint_names_);
    s.put(s.reserve(4), static_cast<std::uint32_t>(r_));
    s_at_.n_hat = s.matrix(n_, r_);
    s_at_.k_hat = s.matrix(nv_, r_);
    s_at_.z_a = s.matrix(nv_, r_);
    s_at_.mu_k = s.matrix(r_, r_);
    s_at_.zeta = s.sequence(static_cast<std::size_t>(r_));
    s_at_.frozen = s.reserve(1);
    s_at_.ruler = s.reserve(8);
    self_motion_out_ = s;
    outputs_laid_out_ = true;
  }

  // ReducedDynamics in `world_frame`: header, mass, v_c, w_b, ee_poses_com (m Poses, 7 float64
  // each), base_orientation, nu_e_oplus, zeta, the seven matrices, decoupling_residual.
  void lay_out_reduced(const std::string & world_frame)
  {
    ffm_cdr::Layout d;
    d_at_.stamp = d.header(world_frame);
    d_at_.mass = d.reserve(8);
    d_at_.v_c = d.doubles(3);
    d_at_.w_b = d.doubles(3);
    d.count(static_cast<std::uint32_t>(m_));
    d_at_.poses = d.doubles(static_cast<std::size_t>(7 * m_));
    d_at_.base_orientation = d.doubles(4);
    d_at_.nu_e = d.sequence(static_cast<std::size_t>(6 * m_));
    d_at_.zeta = d.sequence(static_cast<std::size_t>(r_));
    d_at_.gamma = d.matrix(g_, nv_);
    d_at_.gamma_dot = d.matrix(nv_, nv_);
    d_at_.m_hat = d.matrix(nv_, nv_);
    d_at_.c_hat = d.matrix(nv_, nv_);
    d_at_.m_breve = d.matrix(g_ - 3, g_ - 3);
    d_at_.c_breve = d.matrix(g_ - 3, g_ - 3);
    d_at_.c_c = d.matrix(g_ - 3, 3);
    d_at_.residual = d.reserve(8);
    reduced_out_ = d;
    world_frame_ = world_frame;
    world_frame_laid_out_ = true;
  }

  static bp::object bytes_of(const ffm_cdr::Layout & layout)
  {
    const auto & buf = layout.bytes();
    PyObject * raw = PyBytes_FromStringAndSize(buf.data(), static_cast<Py_ssize_t>(buf.size()));
    if (raw == nullptr) {
      bp::throw_error_already_set();
    }
    return bp::object(bp::handle<>(raw));
  }

  bp::object write_conditioning(long long stamp_ns)
  {
    ffm_cdr::Layout & c = conditioning_out_;
    c.put_stamp(c_at_.stamp, stamp_ns);
    const auto & s = svd_j_.s();
    const double values[4] = {sigma_g_, sigma_max_, kappa_, s(s.size() - 1)};
    for (int k = 0; k < 4; ++k) {
      c.put(c_at_.values[k], values[k]);
    }
    c.put(c_at_.tier, static_cast<std::uint8_t>(tier_now_));
    const double after_tier[3] = {lambda_now_, sigma_c2_, sigma_c3_};
    for (int k = 0; k < 3; ++k) {
      c.put(c_at_.after_tier[k], after_tier[k]);
    }
    c.put(c_at_.ticks, static_cast<std::uint32_t>(ticks_in_tier_));
    c.put_matrix(c_at_.block, block_.transpose());
    c.put_matrix(c_at_.held, held_.transpose());
    c.put(c_at_.limiting, static_cast<std::uint32_t>(limiting_));
    return bytes_of(c);
  }

  bp::object write_self_motion(long long stamp_ns, bool frozen)
  {
    ffm_cdr::Layout & s = self_motion_out_;
    s.put_stamp(s_at_.stamp, stamp_ns);
    if (r_ > 0) {
      s.put_matrix(s_at_.n_hat, n_basis_);
      s.put_matrix(s_at_.k_hat, k_basis_);
      s.put_matrix(s_at_.z_a, z_basis_);
      s.put_matrix(s_at_.mu_k, m_hat_.bottomRightCorner(r_, r_));
      s.put_matrix(s_at_.zeta, zetas_.transpose());
    }
    s.put(s_at_.frozen, static_cast<std::uint8_t>(frozen ? 1 : 0));
    s.put(s_at_.ruler, alpha_sigma_);
    return bytes_of(s);
  }

  template <typename Q, typename V>
  bp::object write_reduced(long long stamp_ns, const Q & q, const V & v)
  {
    ffm_cdr::Layout & d = reduced_out_;
    d.put_stamp(d_at_.stamp, stamp_ns);
    d.put(d_at_.mass, mass_);
    d.put_matrix(d_at_.v_c, nu_.head(3).transpose());
    d.put_matrix(d_at_.w_b, v.segment(3, 3).transpose());
    Eigen::Matrix<double, Eigen::Dynamic, 7, Eigen::RowMajor> poses(m_, 7);
    for (Index i = 0; i < m_; ++i) {
      poses.row(i).head(3) = positions_.row(i);
      // The unit quaternion x y z w of R_wei, w >= 0 (as cdr_out._quaternion_xyzw).
      const Eigen::Quaterniond rotation = Eigen::Quaterniond(rotations_[i]).normalized();
      const Eigen::Vector4d xyzw = rotation.coeffs();
      poses.row(i).tail(4) = (xyzw(3) >= 0.0 ? 1.0 : -1.0) * xyzw.transpose();
    }
    d.put_matrix(d_at_.poses, poses);
    d.put_matrix(d_at_.base_orientation, q.segment(3, 4).transpose());
    d.put_matrix(d_at_.nu_e, nu_.tail(6 * m_).transpose());
    if (r_ > 0) {
      d.put_matrix(d_at_.zeta, zetas_.transpose());
    }
    d.put_matrix(d_at_.gamma, gamma_ext_.topRows(g_));
    d.put_matrix(d_at_.gamma_dot, gamma_ext_dot_);
    d.put_matrix(d_at_.m_hat, m_hat_);
    d.put_matrix(d_at_.c_hat, c_hat_);
    d.put_matrix(d_at_.m_breve, m_hat_.block(3, 3, g_ - 3, g_ - 3));
    d.put_matrix(d_at_.c_breve, c_hat_.block(3, 3, g_ - 3, g_ - 3));
    d.put_matrix(d_at_.c_c, c_hat_.block(3, 0, g_ - 3, 3));
    d.put(d_at_.residual, residual_);
    return bytes_of(d);
  }

  std::string base_frame_, world_frame_;
  std::vector<std::string> joint_names_;
  bool outputs_laid_out_ = false, world_frame_laid_out_ = false;
  ffm_cdr::Layout conditioning_out_, self_motion_out_, reduced_out_;
  struct
  {
    std::size_t stamp, values[4], tier, after_tier[3], ticks, block, held, limiting;
  } c_at_{};
  struct
  {
    std::size_t stamp, n_hat, k_hat, z_a, mu_k, zeta, frozen, ruler;
  } s_at_{};
  struct
  {
    std::size_t stamp, mass, v_c, w_b, poses, base_orientation, nu_e, zeta, gamma, gamma_dot,
      m_hat, c_hat, m_breve, c_breve, c_c, residual;
  } d_at_{};

  // ---- end of the outputs as CDR bytes ----

private:
  // theory.md §Dynamics and §Coordinated map Gamma: the Pinocchio calls, then Gamma and
  // Gamma_dot from Jcom = Ag[:3] / m and the LOCAL EE Jacobians, R_wb = Jcom[:, :3],
  // R_eib = J_ei[:3, :3], EE i's rows J_ei - [R_eic; 0] Jcom, and the transport term of
  // d/dt R_eic.
  void coordinated_maps(const VectorRef & q, const VectorRef & v)
  {
    pinocchio::crba(model_, data_, q);
    mass_matrix_ = data_.M;
    mass_matrix_.triangularView<Eigen::StrictlyLower>() =
      mass_matrix_.transpose().triangularView<Eigen::StrictlyLower>();
    coriolis_ = pinocchio::computeCoriolisMatrix(model_, data_, q, v);
    pinocchio::computeCentroidalMapTimeVariation(model_, data_, q, v);

    const double inv_mass = 1.0 / mass_;
    auto jcom = gamma_ext_.topRows(3);
    jcom = data_.Ag.topRows(3) * inv_mass;
    gamma_ext_dot_.topRows(3) = data_.dAg.topRows(3) * inv_mass;
    gamma_ext_.block(3, 0, 3, nv_).setZero();
    gamma_ext_.block(3, 3, 3, 3).setIdentity();
    if (r_ > 0) {
      gamma_ext_.bottomRows(r_).setZero();
      gamma_ext_dot_.bottomRows(r_).setZero();
    }
    const Matrix3 r_bw = jcom.leftCols(3).transpose();
    jb0_.noalias() = r_bw * jcom;  // [E, -p_bc^x, Jbar_v]
    jb1_.noalias() = r_bw * gamma_ext_dot_.topRows(3);
    for (Index i = 0; i < m_; ++i) {
      const Index row = 6 + 6 * i;
      j_e_.setZero();
      dj_e_.setZero();
      pinocchio::getFrameJacobian(model_, data_, fids_[i], pinocchio::LOCAL, j_e_);
      pinocchio::getFrameJacobianTimeVariation(model_, data_, fids_[i], pinocchio::LOCAL, dj_e_);
      gamma_ext_.middleRows(row, 6) = j_e_;
      gamma_ext_dot_.middleRows(row, 6) = dj_e_;
      const Matrix3 r_eb = j_e_.topLeftCorner(3, 3);
      r_ec_jcom_.noalias() = r_eb * jb0_;  // R_eic Jcom, R_eic = R_eib R_bw
      gamma_ext_.middleRows(row, 3) -= r_ec_jcom_;
      gamma_ext_dot_.middleRows(row, 3).noalias() -= r_eb * jb1_;
      const Eigen::Vector3d w_e = j_e_.bottomRows(3) * v;  // EE i's angular velocity, e_i
      gamma_ext_dot_.middleRows(row, 3).noalias() += skew(w_e) * r_ec_jcom_;
      const pinocchio::SE3 & ee = data_.oMf[fids_[i]];
      positions_.row(i) = (ee.translation() - data_.com[0]).transpose();
      rotations_[i] = ee.rotation();
    }
    nu_.noalias() = gamma_ext_.topRows(g_) * v;  // [v_c; w_b; nu_e1_oplus; ...]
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
    svd_j_.compute(gamma_ext_.block(6, 6, 6 * m_, n_));
    svd_g_.compute(gamma_ext_.topRows(g_));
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

  // Per-EE block and held sigma_min (see reference.ee_conditioning).
  void ee_conditioning()
  {
    const auto & s = svd_j_.s();
    if (m_ == 1) {
      block_(0) = held_(0) = s(s.size() - 1);
      limiting_ = 0;
      return;
    }
    const auto j_oplus = gamma_ext_.block(6, 6, 6 * m_, n_);
    others_.resize(6 * m_ - 6, n_);
    for (Index i = 0; i < m_; ++i) {
      const auto j_i = j_oplus.middleRows(6 * i, 6);
      svd_block_.compute(j_i);
      block_(i) = svd_block_.s()(5);
      others_.topRows(6 * i) = j_oplus.topRows(6 * i);
      others_.bottomRows(6 * (m_ - 1 - i)) = j_oplus.bottomRows(6 * (m_ - 1 - i));
      svd_others_.compute(others_);
      product_.into(held_product_, j_i, kN, svd_others_.vt().bottomRows(n_ - 6 * m_ + 6), kT);
      svd_held_.compute(held_product_);
      held_(i) = svd_held_.s()(5);
    }
    held_.minCoeff(&limiting_);
  }

  // J_oplus^+ = V_r diag(1/s) U^T, each s raised to INVERSE_FLOOR max(s_0, 1).
  void pseudo_inverse()
  {
    const auto & s = svd_j_.s();
    const double s_floor = kInverseFloor * std::max(s(0), 1.0);
    const VectorXd gain = s.cwiseMax(s(s.size() - 1) >= s_floor ? 0.0 : s_floor).cwiseInverse();
    u_gain_.noalias() = svd_j_.u() * gain.asDiagonal();
    product_.into(j_pinv_, svd_j_.vt().topRows(6 * m_), kT, u_gain_, kT);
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
    u_gain_.noalias() = svd_j_.u() * gain.asDiagonal();
    product_.into(j_inv_, svd_j_.vt().topRows(6 * m_), kT, u_gain_, kT);
    lambda_now_ = lambda_j_;
  }

  // n_cur_ times the orthogonal polar factor U V^T of the r x r `a` (LAPACK's SVD, as the
  // reference).
  void rotate_by_polar(const MatrixXd & a)
  {
    svd_r_.compute(a);
    product_.into(polar_, svd_r_.u(), kN, svd_r_.vt(), kN);
    product_.into(n_work_, n_cur_, kN, polar_, kN);
    n_cur_.swap(n_work_);
  }

  // The current kernel basis, continued from the last (see reference.align_basis).
  void align_basis()
  {
    n_cur_ = svd_j_.vt().bottomRows(r_).transpose();
    if (!has_n_prev_) {
      if (r_ == 1) {
        Index i;
        n_cur_.col(0).cwiseAbs().maxCoeff(&i);
        if (n_cur_(i, 0) < 0.0) {
          n_cur_ = -n_cur_;
        }
        return;
      }
      // The r rows of largest norm, ascending index order, the first on a tie.
      const VectorXd norms = n_cur_.rowwise().squaredNorm();
      std::vector<Index> order(static_cast<size_t>(n_));
      for (Index k = 0; k < n_; ++k) {
        order[static_cast<size_t>(k)] = k;
      }
      std::stable_sort(order.begin(), order.end(),
                       [&norms](Index a, Index b) { return norms(a) > norms(b); });
      std::sort(order.begin(), order.begin() + r_);
      MatrixXd rows(r_, r_);
      for (Index k = 0; k < r_; ++k) {
        rows.row(k) = n_cur_.row(order[static_cast<size_t>(k)]);
      }
      rotate_by_polar(rows.transpose());
      return;
    }
    if (r_ == 1) {
      if (n_cur_.col(0).dot(n_prev_.col(0)) < 0.0) {
        n_cur_ = -n_cur_;
      }
      return;
    }
    product_.into(cross_, n_cur_, kT, n_prev_, kN);
    rotate_by_polar(cross_);
  }

  // theory.md §Self-motion basis and the ruler rows of Gamma_ext_dot.
  void self_motion_ruler(bool frozen)
  {
    align_basis();
    if (frozen) {
      n_basis_ = freeze_n_;
      k_basis_ = freeze_k_;
      z_basis_ = freeze_z_;
      gamma_ext_.bottomRows(r_) = z_basis_.transpose();
      product_.into(alpha_, z_basis_.bottomRows(n_), kT, n_cur_, kN);
      if (r_ == 1) {
        alignment_ = alpha_(0, 0);
        alpha_sigma_ = std::abs(alignment_);
      } else {
        svd_r_.compute(alpha_);
        alpha_sigma_ = alignment_ = svd_r_.s()(r_ - 1);
      }
      return;
    }
    alpha_.setIdentity(r_, r_);
    n_basis_ = n_cur_;
    const auto jbar_v = jb0_.rightCols(n_);
    // [K_hat, K_dot] side by side, so that M multiplies both in one product.
    k_both_.setZero(nv_, 2 * r_);
    auto k_basis = k_both_.leftCols(r_), k_dot = k_both_.rightCols(r_);
    k_basis.topRows(3).noalias() = -jbar_v * n_basis_;
    k_basis.bottomRows(n_) = n_basis_;
    // K_dot = [-R_bw dJcom K_hat - Jbar_v N_dot; 0; N_dot], N_dot = -J^+ Jdot_oplus N_hat.
    product_.into(jdot_n_, gamma_ext_dot_.block(6, 6, 6 * m_, n_), kN, n_basis_, kN);
    product_(k_dot.bottomRows(n_), j_pinv_, kN, jdot_n_, kN, -1.0);
    k_dot.topRows(3).noalias() = -jb1_ * k_basis;
    k_dot.topRows(3).noalias() -= jbar_v * k_dot.bottomRows(n_);
    k_basis_ = k_basis;
    // [M K_hat, M K_dot], then K_hat^T times it: [mu_K, X], X = K^T M K_dot.
    product_.into(mk_both_, mass_matrix_, kN, k_both_, kN);
    product_.into(kt_mk_, k_basis, kT, mk_both_, kN);
    const auto mk = mk_both_.leftCols(r_), mk_dot = mk_both_.rightCols(r_);
    const auto x = kt_mk_.rightCols(r_);
    mu_ = kt_mk_.leftCols(r_);
    mu_ = 0.5 * (mu_ + mu_.transpose()).eval();
    // mu_dot = S + S^T, S = K^T C K + K^T M K_dot (Mdot = C + C^T; the matrix form), summed
    // as K^T Mdot K + X + X^T, from the Mdot K that Z_dot needs too.
    mdot_ = coriolis_ + coriolis_.transpose();
    product_.into(z_num_, mdot_, kN, k_basis, kN);
    product_.into(mu_dot_, k_basis, kT, z_num_, kN);
    mu_dot_ += x + x.transpose();
    mu_dot_ = 0.5 * (mu_dot_ + mu_dot_.transpose()).eval();
    // Z_dot = (Mdot K + M K_dot - Z_a mu_dot) mu_K^-1.
    z_num_ += mk_dot;
    if (r_ == 1) {
      z_basis_ = mk / mu_(0, 0);
      z_basis_.topRows(3).setZero();
      z_num_ -= z_basis_ * mu_dot_(0, 0);
      z_dot_ = z_num_ / mu_(0, 0);
    } else {
      // mu_K^-1 once (r x r, from its Cholesky factor), then products instead of two
      // triangular solves with N right-hand sides each.
      llt_.compute(mu_);
      mu_inv_ = llt_.solve(MatrixXd::Identity(r_, r_));
      z_basis_.resize(nv_, r_);
      z_basis_.topRows(3).setZero();
      product_(z_basis_.bottomRows(nv_ - 3), mk.bottomRows(nv_ - 3), kN, mu_inv_, kN);
      product_(z_num_, z_basis_, kN, mu_dot_, kN, -1.0, 1.0);
      product_.into(z_dot_, z_num_, kN, mu_inv_, kN);
    }
    gamma_ext_dot_.bottomRows(r_).rightCols(nv_ - 3) = z_dot_.bottomRows(nv_ - 3).transpose();
    gamma_ext_.bottomRows(r_) = z_basis_.transpose();
  }

  // Gamma_ext^-1 block-wise (see reference.structured_inverse): near an exact singularity,
  // and for a fresh ruler (alpha = Z_q^T N_hat = E, its inverse E) at every tick.
  void structured_inverse()
  {
    if (!has_pinv_) {
      pseudo_inverse();
    }
    const Index e = 6 * m_;
    inv_.setZero(nv_, nv_);
    inv_.block(3, 3, 3, 3).setIdentity();
    // X = -J^+ H, H = [J_oplus's w_b columns, -E]: [-J^+ H_w, J^+].
    auto x = inv_.block(6, 3, n_, 3 + e);
    product_(x.leftCols(3), j_pinv_, kN, gamma_ext_.block(6, 3, e, 3), kN, -1.0);
    x.rightCols(e) = j_pinv_;
    if (r_ > 0) {
      auto p_zeta = inv_.block(6, g_, n_, r_);
      if (tier_now_ == kFrozen) {
        // alpha^-1 with its singular values raised to INVERSE_FLOOR. For r > 1 svd_r_ holds
        // alpha's SVD already: self_motion_ruler's frozen branch made it last, just before.
        if (r_ == 1) {
          svd_r_.compute(alpha_);
        }
        const VectorXd gain = svd_r_.s().cwiseMax(kInverseFloor).cwiseInverse();
        u_gain_.noalias() = svd_r_.u() * gain.asDiagonal();
        product_.into(polar_, svd_r_.vt(), kT, u_gain_, kT);
        product_(p_zeta, n_cur_, kN, polar_, kN);
      } else {
        p_zeta = n_cur_;
      }
      const auto z_a = gamma_ext_.bottomRows(r_);
      product_.into(ruler_row_, z_a.rightCols(n_), kN, x, kN);
      ruler_row_.leftCols(3) += z_a.middleCols(3, 3);
      product_(x, p_zeta, kN, ruler_row_, kN, -1.0, 1.0);
    }
    const Matrix3 r_bw = gamma_ext_.topLeftCorner(3, 3).transpose();
    // jb0_ = R_bw Jcom = [E, -p_bc^x, Jbar_v], from coordinated_maps.
    inv_.topRows(3).noalias() = -jb0_.rightCols(n_) * inv_.bottomRows(n_);
    inv_.topLeftCorner(3, 3) = r_bw;
    inv_.block(0, 3, 3, 3) -= jb0_.middleCols(3, 3);
  }

  // Gamma_ext^-1 from the n x n LU inverse of D = Gamma_ext[6:, 6:] ([J_oplus; Z_q^T]), false
  // if D is exactly singular. Gamma_ext = [[R_wb, A, B], [0, E, 0], [0, C, D]] in row blocks
  // (CoM | base rate | EEs and ruler) and column blocks (v_b | w_b | qdot): the first block
  // column is [R_wb; 0; 0] (to round-off for the EE rows, exactly for the ruler's, Z_a[:3] =
  // 0), so qdot = D^-1 (y_3 - C w_b), w_b = y_2, v_b = R_wb^T (y_1 - A w_b - B qdot): the
  // reference's LU inverse, without its work on the known blocks.
  bool block_inverse()
  {
    lu_.compute(gamma_ext_.block(6, 6, n_, n_));
    if (!(lu_.matrixLU().diagonal().array() != 0.0).all()) {
      return false;
    }
    inv_.setZero(nv_, nv_);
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

  // theory.md §Reduced equations of motion: M_hat = G^-T M G^-1,
  // C_hat = G^-T (C - M G^-1 G_dot) G^-1 with G = Gamma_ext.
  void reduced_dynamics()
  {
    // A frozen ruler (alpha != E) away from the singularity takes the LU of block_inverse;
    // every other tick the block-wise inverse from J_oplus^+: fewer and larger products.
    const bool done = tier_now_ == kFrozen && sigma_g_ > kLuFloor * sigma_max_ &&
      alpha_sigma_ > kLuFloor && block_inverse();
    if (!done) {
      structured_inverse();
    }
    product_.into(m_inv_, mass_matrix_, kN, inv_, kN);
    // M_hat is symmetric: its lower triangle, mirrored.
    product_.into(m_hat_, inv_, kT, m_inv_, kN);
    m_hat_.triangularView<Eigen::StrictlyUpper>() = m_hat_.transpose();
    work_ = coriolis_;
    product_(work_, m_inv_, kN, gamma_ext_dot_, kN, -1.0, 1.0);
    product_.into(c_inner_, work_, kN, inv_, kN);
    product_.into(c_hat_, inv_, kT, c_inner_, kN);
    // Off the diagonal blocks (v_c | w_b and EEs | ruler), by symmetry the strictly lower ones.
    const Index e = g_ - 3;
    double off = m_hat_.block(3, 0, nv_ - 3, 3).cwiseAbs().maxCoeff();
    if (r_ > 0) {
      off = std::max(off, m_hat_.block(g_, 3, r_, e).cwiseAbs().maxCoeff());
    }
    residual_ = off / m_hat_.cwiseAbs().maxCoeff();
  }

  void put(bp::object & d, int i, PyObject * value)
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

  void put_shared(bp::object & d, int i, PyObject * value)
  {
    Py_INCREF(value);
    put(d, i, value);
  }

  // A new (m, 3, 3) float64 array of the EE rotations.
  PyObject * rotations_to_numpy() const
  {
    npy_intp dims[3] = {static_cast<npy_intp>(m_), 3, 3};
    PyObject * arr = PyArray_SimpleNew(3, dims, NPY_DOUBLE);
    if (arr == nullptr) {
      bp::throw_error_already_set();
    }
    double * out = static_cast<double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(arr)));
    for (Index i = 0; i < m_; ++i) {
      Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(out + 9 * i) = rotations_[i];
    }
    return arr;
  }

  // The dict of the Tick of the tick just run, after its keep_history().
  bp::object fields(bool frozen)
  {
    if (frozen) {
      frozen_objects();
    }
    // A copy of the template has every key: filling it replaces values, never grows it.
    bp::object d{bp::handle<>(PyDict_Copy(fields_template_.ptr()))};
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
    put(d, i++, vector_to_numpy(nu_.tail(6 * m_)));
    // Gamma, Gamma_dot, J_oplus and the blocks of M_hat and C_hat are views of the arrays of
    // Gamma_ext, Gamma_ext_dot, M_hat and C_hat, as the reference's.
    const Ref gamma_ext(matrix_to_numpy(gamma_ext_));
    const Ref gamma_ext_dot(matrix_to_numpy(gamma_ext_dot_));
    const Ref m_hat(matrix_to_numpy(m_hat_, true));
    const Ref c_hat(matrix_to_numpy(c_hat_));
    put(d, i++, view_of(gamma_ext.get(), 6, 6, 6 * m_, n_));
    // The inverse and the basis of a frozen tick are those it froze, as objects.
    if (frozen) {
      put_shared(d, i++, freeze_j_inv_obj_.get());
    } else {
      // The dict takes the new array's reference; share_inverse takes one of its own.
      PyObject * j_inv = matrix_to_numpy(j_inv_);
      share_inverse(j_inv);
      put(d, i++, j_inv);
    }
    put(d, i++, view_of(gamma_ext.get(), 0, 0, g_, nv_));
    put(d, i++, view_of(gamma_ext_dot.get(), 0, 0, g_, nv_));
    put_shared(d, i++, gamma_ext.get());
    put_shared(d, i++, gamma_ext_dot.get());
    put(d, i++, matrix_to_numpy(inv_));
    put(d, i++, matrix_to_numpy(mass_matrix_, true));
    put(d, i++, matrix_to_numpy(coriolis_));
    put_shared(d, i++, m_hat.get());
    put_shared(d, i++, c_hat.get());
    put(d, i++, view_of(m_hat.get(), 3, 3, g_ - 3, g_ - 3));
    put(d, i++, view_of(c_hat.get(), 3, 3, g_ - 3, g_ - 3));
    put(d, i++, view_of(c_hat.get(), 3, 0, g_ - 3, 3));
    put(d, i++, PyFloat_FromDouble(residual_));
    // n_basis, k_basis, z_basis: made here, put after the per-EE fields.
    PyObject * basis[3] = {nullptr, nullptr, nullptr};
    bool shared = false;
    if (r_ == 0) {
      basis[0] = matrix_to_numpy(MatrixXd(n_, 0));
      basis[1] = matrix_to_numpy(MatrixXd(nv_, 0));
      basis[2] = matrix_to_numpy(MatrixXd(nv_, 0));
    } else if (frozen) {
      for (int k = 0; k < 3; ++k) {
        basis[k] = freeze_objs_[k].get();
      }
      shared = true;
    } else {
      basis[0] = matrix_to_numpy(n_basis_);
      basis[1] = matrix_to_numpy(k_basis_);
      basis[2] = matrix_to_numpy(z_basis_);
      share_basis(basis);  // its own references: the dict takes the new arrays'
    }
    put(d, i++, PyFloat_FromDouble(alignment_));
    put_shared(d, i++, ee_frames_.ptr());
    put(d, i++, PyLong_FromLong(static_cast<long>(r_)));
    put(d, i++, matrix_to_numpy(positions_));
    put(d, i++, rotations_to_numpy());
    put(d, i++, vector_to_numpy(block_));
    put(d, i++, vector_to_numpy(held_));
    put(d, i++, PyLong_FromLong(static_cast<long>(limiting_)));
    for (int k = 0; k < 3; ++k) {
      shared ? put_shared(d, i++, basis[k]) : put(d, i++, basis[k]);
    }
    put(d, i++, view_of(m_hat.get(), g_, g_, r_, r_));
    put(d, i++, vector_to_numpy(zetas_));
    put(d, i++, PyFloat_FromDouble(alpha_sigma_));
    return d;
  }

  // The array of the inverse keep_history() kept, as a later frozen Tick shares it: this
  // Tick's own (read-only), unless this tick may not freeze.
  void share_inverse(PyObject * j_inv)
  {
    if (freeze_unavailable_) {
      return;
    }
    make_read_only(j_inv);
    Py_INCREF(j_inv);
    freeze_j_inv_obj_.reset(j_inv);
  }

  // The arrays of the basis keep_history() kept, as share_inverse.
  void share_basis(PyObject * const arrays[3])
  {
    if (freeze_unavailable_) {
      return;
    }
    for (int k = 0; k < 3; ++k) {
      make_read_only(arrays[k]);
      Py_INCREF(arrays[k]);
      freeze_objs_[k].reset(arrays[k]);
    }
  }

  VectorXd q_parts_, v_parts_;  // step_cdr_parts_if_valid's q and v
  pinocchio::Model model_;
  pinocchio::Data data_;
  std::vector<pinocchio::FrameIndex> fids_;
  Index nv_, n_, m_, g_, r_;
  Svd svd_j_, svd_g_, svd_block_, svd_others_, svd_held_, svd_r_;
  ffm_blas::Products product_;
  double mass_;
  bp::object tiers_[3];
  bp::object keys_[kFieldCount];
  bp::dict fields_template_;  // every key, in field order: a tick's dict is its copy
  bp::object ee_frames_;

  double sigma_c2_ = 0.0, sigma_c3_ = 0.0, lambda_j_ = 1.0, hysteresis_ = 0.0;
  int tier_ = -1, ticks_in_tier_ = 0, tier_now_ = kExact;
  bool freeze_unavailable_ = false, has_pinv_ = false, has_n_prev_ = false;
  bool has_freeze_ = false;

  MatrixXd mass_matrix_, coriolis_, gamma_ext_, gamma_ext_dot_, jb0_, jb1_;
  Matrix6x j_e_, dj_e_;  // EE i's LOCAL Jacobian and its time variation
  MatrixXd r_ec_jcom_, j_pinv_, j_inv_, inv_, m_inv_, m_hat_, c_hat_, work_, c_inner_;
  MatrixXd others_, held_product_, positions_, mdot_;
  MatrixXd n_cur_, n_prev_, n_basis_, k_basis_, z_basis_, z_dot_, alpha_;
  // Work matrices of the stages, kept to reuse their memory.
  MatrixXd u_gain_, polar_, n_work_, cross_, k_both_, jdot_n_, mk_both_, kt_mk_, mu_, mu_dot_;
  MatrixXd z_num_, mu_inv_, ruler_row_;
  VectorXd nu_, zetas_, block_, held_;
  Index limiting_ = 0;
  std::vector<Matrix3> rotations_;
  Eigen::PartialPivLU<MatrixXd> lu_;
  Eigen::LLT<MatrixXd> llt_;
  double sigma_g_ = 0.0, sigma_max_ = 0.0, kappa_ = 0.0, lambda_now_ = 0.0, residual_ = 0.0;
  double alpha_sigma_ = 1.0, alignment_ = 1.0;

  MatrixXd freeze_j_inv_;
  double freeze_lambda_ = 0.0;
  MatrixXd freeze_n_, freeze_k_, freeze_z_;
  Ref freeze_j_inv_obj_;
  Ref freeze_objs_[3];  // n_basis, k_basis, z_basis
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
  bp::def("joint_state_from_cdr", &ffm_cdr::joint_state_from_cdr, bp::args("raw"),
          "A sensor_msgs/JointState's CDR bytes as (stamp_ns, names, position, velocity); "
          "ValueError if they do not decode (as ffm_dynamics.runtime.cdr).");
  bp::def("base_q_v_from_cdr", &ffm_cdr::base_q_v_from_cdr, bp::args("raw"),
          "A nav_msgs/Odometry's CDR bytes as (stamp_ns, frame_id, q_base, v_base, None), "
          "checked and normalised as state_from_ros does; for a state it refuses, (stamp_ns, "
          "frame_id, pose, twist, (reason, field, quaternion norm)); ValueError if they do "
          "not decode.");
  bp::class_<ffm_cdr::JointStatePicker, boost::noncopyable>(
    "JointStatePicker",
    "The n arm joints of sensor_msgs/JointState CDR bytes in model order, for the names "
    "JointStateReader last matched (remember); None for any other message.",
    bp::init<int>(bp::args("self", "n")))
    .def("remember", &ffm_cdr::JointStatePicker::remember, bp::args("self", "names", "index"),
         "The names of the joint states to pick from and the message position of each arm "
         "joint, in model order.")
    .def("pick", &ffm_cdr::JointStatePicker::pick, bp::args("self", "raw"),
         "(stamp_ns, positions, velocities) in model order, or None.");
  bp::scope().attr("MAX_ABS_VALUE") = ffm_state::kMaxAbsValue;
  bp::scope().attr("QUATERNION_NORM_TOLERANCE") = ffm_state::kQuaternionNormTolerance;
  bp::scope().attr("MAX_SQUARED") = kMaxSquared;
  bp::scope().attr("UNIT_NORM2_SLACK") = kUnitNorm2Slack;
  bp::class_<CompiledTick, boost::noncopyable>(
    "CompiledTick",
    "The tick of DynamicsCore for one pinocchio.Model (copied), its EE frame indices (an int "
    "or a sequence, in row-block order) and the Tier members (EXACT, DAMPED, FROZEN).",
    bp::init<bp::object, bp::object, bp::object>(
      bp::args("self", "model", "ee_frame_ids", "tiers")))
    .def("set_thresholds", &CompiledTick::set_thresholds,
         bp::args("self", "sigma_c2", "sigma_c3", "lambda_j", "hysteresis"),
         "The validated tier parameters in force from the next tick.")
    .def("reset", &CompiledTick::reset, bp::args("self"), "Forget the history.")
    .def("step", &CompiledTick::step, bp::args("self", "q", "v"),
         "One tick at validated float64 q (7+n), v (6+n): the dict of Tick's fields.")
    .def("step_if_valid", &CompiledTick::step_if_valid, bp::args("self", "q", "v"),
         "step(q, v) if validate_state would pass q and v unchanged (float64 vectors, within "
         "its limits), else None.")
    .def("unavoidable", &CompiledTick::unavoidable, bp::args("self", "q", "v"),
         "Only the Pinocchio calls and the SVDs of a tick (the bench's compiled floor); "
         "changes no state a tick reads before it writes it.")
    .def("set_output_names", &CompiledTick::set_output_names,
         bp::args("self", "base_frame", "joint_names"),
         "The base frame and the n arm joint names the CDR outputs of step_cdr carry.")
    .def("step_cdr", &CompiledTick::step_cdr,
         bp::args("self", "q", "v", "stamp_ns", "world_frame", "reduced"),
         "One tick as step, its outputs as CDR bytes: (conditioning, self_motion, "
         "reduced_dynamics or None, tier, sigma_g).")
    .def("step_cdr_if_valid", &CompiledTick::step_cdr_if_valid,
         bp::args("self", "q", "v", "stamp_ns", "world_frame", "reduced"),
         "step_cdr(q, v, ...) if validate_state would pass q and v unchanged, else None.")
    .def("step_cdr_parts_if_valid", &CompiledTick::step_cdr_parts_if_valid,
         bp::args("self", "q_base", "v_base", "q_arm", "v_arm", "stamp_ns", "world_frame",
                  "reduced"),
         "step_cdr at q = (q_base, q_arm), v = (v_base, v_arm) if the four are float64 vectors "
         "of sizes 7, 6, n, n and validate_state would pass q and v unchanged, else None.")
    .def("last_tick_fields", &CompiledTick::last_tick_fields, bp::args("self"),
         "The dict of Tick's fields of the last step_cdr, right after it succeeded.");
}
