// SPDX-License-Identifier: Apache-2.0
//
// The node's two inputs read from their CDR bytes: the C++ side of
// ffm_dynamics/runtime/cdr.py, whose readers are the specification (tests/runtime/
// test_compiled_cdr.py compares the two on fuzzed bytes, value for value and refusal for
// refusal). OMG XCDR version 1, either byte order (the encapsulation id says which): a 4-byte
// header, then the fields in order, each aligned to its own size counted from the end of the
// header; a string is a uint32 length counting its NUL, then its bytes (UTF-8, strictly
// decoded, as Python's str); a sequence is a uint32 count, then the elements (an empty one has
// no padding). Every count is checked against the bytes left, every read against the end.
// A buffer that does not decode raises Python's ValueError (UnicodeDecodeError for a string
// that is not UTF-8), which the Python side reports as <input>_malformed.

#ifndef FFM_DYNAMICS_CORE_CPP_CDR_READER_HPP_
#define FFM_DYNAMICS_CORE_CPP_CDR_READER_HPP_

#include <boost/python.hpp>
#include <numpy/arrayobject.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "base_state.hpp"

namespace ffm_cdr
{

namespace bp = boost::python;

// Raise Python's ValueError with `message`.
[[noreturn]] inline void malformed(const std::string & message)
{
  PyErr_SetString(PyExc_ValueError, message.c_str());
  bp::throw_error_already_set();
  throw std::logic_error(message);  // not reached: throw_error_already_set throws
}

inline bool host_is_little_endian()
{
  const std::uint16_t one = 1;
  unsigned char low = 0;
  std::memcpy(&low, &one, 1);
  return low == 1;
}

// A new 1-D float64 NumPy array of n entries, its data at `out` for the caller to fill.
inline PyObject * new_vector(npy_intp n, double *& out)
{
  npy_intp dims[1] = {n};
  PyObject * arr = PyArray_SimpleNew(1, dims, NPY_DOUBLE);
  if (arr == nullptr) {
    bp::throw_error_already_set();
  }
  out = static_cast<double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(arr)));
  return arr;
}

// Reads XCDR1 fields one after the other from a buffer the caller keeps alive.
class Reader
{
public:
  Reader(const char * data, std::size_t size)
  : data_(data), size_(size)
  {
    if (size < 2 || data[0] != 0 || (data[1] != 0 && data[1] != 1)) {
      malformed("CDR encapsulation is not XCDR1 (00 01 little endian, 00 00 big endian)");
    }
    swap_ = (data[1] == 1) != host_is_little_endian();
  }

  // header.stamp [ns]: int32 seconds, uint32 nanoseconds.
  long long stamp_ns()
  {
    align(4);
    need(8);
    const std::int32_t sec = static_cast<std::int32_t>(word<std::uint32_t>());
    const std::uint32_t nanosec = word<std::uint32_t>();
    return static_cast<long long>(sec) * 1000000000LL + nanosec;
  }

  // A sequence's length, at most the bytes left after it.
  std::uint32_t count()
  {
    align(4);
    need(4);
    const std::uint32_t n = word<std::uint32_t>();
    if (n > size_ - pos_) {
      malformed("a length of " + std::to_string(n) + " runs past the end of " +
                std::to_string(size_) + " bytes");
    }
    return n;
  }

  // A string as a new Python str (its NUL left out).
  PyObject * string()
  {
    const std::uint32_t n = count();
    const std::size_t start = pos_;
    pos_ += n;
    PyObject * text = PyUnicode_DecodeUTF8(data_ + start, n > 0 ? n - 1 : 0, "strict");
    if (text == nullptr) {
      bp::throw_error_already_set();
    }
    return text;
  }

  // A string's bytes as Python's str holds them (the NUL, or whatever byte ends it, left
  // out), not decoded.
  std::pair<const char *, std::size_t> string_bytes()
  {
    const std::uint32_t n = count();
    const char * start = data_ + pos_;
    pos_ += n;
    return {start, n > 0 ? n - 1 : 0};
  }

  // Where `n` float64 start (checked to lie within the buffer); read them with value().
  const char * doubles_at(std::uint32_t n)
  {
    if (n == 0) {
      return data_ + std::min(pos_, size_);
    }
    align(8);
    if (pos_ > size_ || size_ - pos_ < 8 * static_cast<std::size_t>(n)) {
      malformed(std::to_string(n) + " float64 at byte " + std::to_string(pos_) +
                " run past the end of " + std::to_string(size_) + " bytes");
    }
    const char * start = data_ + pos_;
    pos_ += 8 * static_cast<std::size_t>(n);
    return start;
  }

  // The i-th float64 from `at` (of doubles_at), in the host's order.
  double value(const char * at, std::size_t i) const
  {
    char raw[8];
    std::memcpy(raw, at + 8 * i, 8);
    if (swap_) {
      std::reverse(raw, raw + 8);
    }
    double x;
    std::memcpy(&x, raw, 8);
    return x;
  }

  // `n` float64 as a new 1-D NumPy array in the host's order.
  PyObject * doubles(std::uint32_t n)
  {
    const char * at = doubles_at(n);
    double * out = nullptr;
    PyObject * arr = new_vector(n, out);
    for (std::uint32_t i = 0; i < n; ++i) {
      out[i] = value(at, i);
    }
    return arr;
  }

private:
  void align(std::size_t size) { pos_ += (size - (pos_ - 4) % size) % size; }

  void need(std::size_t bytes)
  {
    if (pos_ > size_ || size_ - pos_ < bytes) {
      malformed("reading " + std::to_string(bytes) + " bytes at byte " + std::to_string(pos_) +
                " runs past the end of " + std::to_string(size_) + " bytes");
    }
  }

  template <typename T>
  T word()
  {
    unsigned char raw[sizeof(T)];
    std::memcpy(raw, data_ + pos_, sizeof(T));
    if (swap_) {
      std::reverse(raw, raw + sizeof(T));
    }
    T value;
    std::memcpy(&value, raw, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }

  const char * data_;
  std::size_t size_;
  std::size_t pos_ = 4;
  bool swap_ = false;
};

// The bytes of a buffer object (bytes, bytearray, memoryview), released at scope end.
class Bytes
{
public:
  explicit Bytes(const bp::object & raw)
  {
    if (PyObject_GetBuffer(raw.ptr(), &view_, PyBUF_SIMPLE) != 0) {
      bp::throw_error_already_set();
    }
  }
  Bytes(const Bytes &) = delete;
  Bytes & operator=(const Bytes &) = delete;
  ~Bytes() { PyBuffer_Release(&view_); }
  const char * data() const { return static_cast<const char *>(view_.buf); }
  std::size_t size() const { return static_cast<std::size_t>(view_.len); }

private:
  Py_buffer view_;
};

inline bp::object steal(PyObject * p)
{
  return bp::object(bp::handle<>(p));
}

// sensor_msgs/JointState: (stamp [ns], names (tuple of str), position, velocity); frame_id and
// effort are read (a well-formed message has them) and dropped.
inline bp::object joint_state_from_cdr(const bp::object & raw)
{
  const Bytes bytes(raw);
  Reader r(bytes.data(), bytes.size());
  const long long stamp_ns = r.stamp_ns();
  steal(r.string());  // header.frame_id
  const std::uint32_t count = r.count();
  const bp::object names = steal(PyTuple_New(count));
  for (std::uint32_t i = 0; i < count; ++i) {
    PyTuple_SET_ITEM(names.ptr(), i, r.string());
  }
  const bp::object position = steal(r.doubles(r.count()));
  const bp::object velocity = steal(r.doubles(r.count()));
  steal(r.doubles(r.count()));  // effort
  return bp::make_tuple(stamp_ns, names, position, velocity);
}

// Odometry's tail: pose (7), its covariance (36), twist (6), its covariance (36).
constexpr std::uint32_t kOdometryDoubles = 7 + 36 + 6 + 36;

const char * const kBaseFields[3] = {"base_position", "base_quaternion_xyzw",
                                     "base_twist_in_base"};
const char * const kBaseReasons[4] = {"", "nan", "range", "quaternion"};

// A new 1-D float64 array of the n values at `from`.
inline bp::object array_of(const double * from, npy_intp n)
{
  double * out = nullptr;
  const bp::object arr = steal(new_vector(n, out));
  std::memcpy(out, from, static_cast<std::size_t>(n) * sizeof(double));
  return arr;
}

// nav_msgs/Odometry read as ffm_dynamics/runtime/cdr.py's base_state_from_cdr reads it (its
// child_frame_id and covariances read and dropped), its pose and twist checked and made
// (q_base, v_base) as state_from_ros makes them (base_state.hpp): (stamp [ns], frame_id,
// q_base (7), v_base (6), None), or, for a state state_from_ros refuses, (stamp, frame_id,
// the pose as read (7), the twist as read (6), (reason, field name, quaternion norm)).
inline bp::object base_q_v_from_cdr(const bp::object & raw)
{
  const Bytes bytes(raw);
  Reader r(bytes.data(), bytes.size());
  const long long stamp_ns = r.stamp_ns();
  const bp::object frame_id = steal(r.string());
  steal(r.string());  // child_frame_id: the base frame, which the robot model names
  const char * at = r.doubles_at(kOdometryDoubles);
  double pose[7], twist[6], q_base[7], v_base[6];
  for (std::size_t i = 0; i < 7; ++i) {
    pose[i] = r.value(at, i);
  }
  for (std::size_t i = 0; i < 6; ++i) {
    twist[i] = r.value(at, 43 + i);
  }
  const ffm_state::BaseVerdict verdict = ffm_state::base_q_v(pose, twist, q_base, v_base);
  if (verdict.check != ffm_state::BaseCheck::kOk) {
    return bp::make_tuple(stamp_ns, frame_id, array_of(pose, 7), array_of(twist, 6),
                          bp::make_tuple(kBaseReasons[static_cast<int>(verdict.check)],
                                         kBaseFields[verdict.field], verdict.norm));
  }
  return bp::make_tuple(stamp_ns, frame_id, array_of(q_base, 7), array_of(v_base, 6),
                        bp::object());
}

// The arm's joints of sensor_msgs/JointState bytes in the robot's order, for messages whose
// names are those of the last one JointStateReader (ffm_dynamics/runtime/inputs.py, the rule)
// matched: remember() is told those names and the index it found. Any other message (other
// names, lengths that do not match the names, bytes that do not decode) gives None, and the
// Python side takes it the readable way, so that every refusal is made there.
class JointStatePicker
{
public:
  explicit JointStatePicker(int n) : n_(n) {}

  // `names` (str, as a joint state's) and `index` (n positions in names, the robot's joints
  // in model order).
  void remember(const bp::object & names, const bp::object & index)
  {
    std::vector<std::string> kept;
    const long count = bp::len(names);
    for (long i = 0; i < count; ++i) {
      Py_ssize_t size = 0;
      const char * utf8 = PyUnicode_AsUTF8AndSize(bp::object(names[i]).ptr(), &size);
      if (utf8 == nullptr) {
        bp::throw_error_already_set();
      }
      kept.emplace_back(utf8, static_cast<std::size_t>(size));
    }
    std::vector<std::size_t> order;
    if (bp::len(index) != n_) {
      throw std::invalid_argument(std::to_string(n_) + " indices expected");
    }
    for (long i = 0; i < n_; ++i) {
      const long k = bp::extract<long>(index[i])();
      if (k < 0 || k >= count) {
        throw std::invalid_argument("joint index out of range");
      }
      order.push_back(static_cast<std::size_t>(k));
    }
    names_ = std::move(kept);
    index_ = std::move(order);
    remembered_ = true;
  }

  // (stamp [ns], positions (n), velocities (n)) in model order, or None (see the class).
  bp::object pick(const bp::object & raw)
  {
    if (!remembered_) {
      return bp::object();
    }
    try {
      const Bytes bytes(raw);
      Reader r(bytes.data(), bytes.size());
      const long long stamp_ns = r.stamp_ns();
      steal(r.string());  // header.frame_id: decoded, as the Python reader refuses bad UTF-8
      const std::uint32_t count = r.count();
      if (count != names_.size()) {
        return bp::object();
      }
      for (std::uint32_t i = 0; i < count; ++i) {
        const auto name = r.string_bytes();
        if (name.second != names_[i].size() ||
            std::memcmp(name.first, names_[i].data(), name.second) != 0)
        {
          return bp::object();
        }
      }
      const std::uint32_t positions = r.count();
      const char * p = r.doubles_at(positions);
      const std::uint32_t velocities = r.count();
      const char * v = r.doubles_at(velocities);
      r.doubles_at(r.count());  // effort: its length is part of a well-formed message
      if (positions != count || velocities != count) {
        return bp::object();
      }
      double * q_out = nullptr;
      double * qd_out = nullptr;
      const bp::object q = steal(new_vector(n_, q_out));
      const bp::object qd = steal(new_vector(n_, qd_out));
      for (int i = 0; i < n_; ++i) {
        q_out[i] = r.value(p, index_[i]);
        qd_out[i] = r.value(v, index_[i]);
      }
      return bp::make_tuple(stamp_ns, q, qd);
    } catch (const bp::error_already_set &) {
      PyErr_Clear();  // the readable way refuses it with its reason
      return bp::object();
    }
  }

private:
  long n_;
  bool remembered_ = false;
  std::vector<std::string> names_;
  std::vector<std::size_t> index_;
};

}  // namespace ffm_cdr

#endif  // FFM_DYNAMICS_CORE_CPP_CDR_READER_HPP_
