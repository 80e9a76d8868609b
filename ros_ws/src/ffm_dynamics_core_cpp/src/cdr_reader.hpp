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
#include <string>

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

  // `n` float64 as a new 1-D NumPy array in the host's order.
  PyObject * doubles(std::uint32_t n)
  {
    npy_intp dims[1] = {static_cast<npy_intp>(n)};
    if (n > 0) {
      align(8);
      if (pos_ > size_ || size_ - pos_ < 8 * static_cast<std::size_t>(n)) {
        malformed(std::to_string(n) + " float64 at byte " + std::to_string(pos_) +
                  " run past the end of " + std::to_string(size_) + " bytes");
      }
    }
    PyObject * arr = PyArray_SimpleNew(1, dims, NPY_DOUBLE);
    if (arr == nullptr) {
      bp::throw_error_already_set();
    }
    char * out = static_cast<char *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(arr)));
    for (std::uint32_t i = 0; i < n; ++i) {
      char value[8];
      std::memcpy(value, data_ + pos_ + 8 * static_cast<std::size_t>(i), 8);
      if (swap_) {
        std::reverse(value, value + 8);
      }
      std::memcpy(out + 8 * static_cast<std::size_t>(i), value, 8);
    }
    pos_ += 8 * static_cast<std::size_t>(n);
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

// A new 1-D float64 array of values[start, start + n).
inline bp::object part(const bp::object & values, npy_intp start, npy_intp n)
{
  npy_intp dims[1] = {n};
  PyObject * arr = PyArray_SimpleNew(1, dims, NPY_DOUBLE);
  if (arr == nullptr) {
    bp::throw_error_already_set();
  }
  const double * from =
    static_cast<const double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(values.ptr())));
  std::memcpy(PyArray_DATA(reinterpret_cast<PyArrayObject *>(arr)), from + start,
              static_cast<std::size_t>(n) * sizeof(double));
  return steal(arr);
}

// nav_msgs/Odometry: (stamp [ns], frame_id, position (3), quaternion x y z w (4), twist (6));
// child_frame_id and the covariances are read and dropped.
inline bp::object base_state_from_cdr(const bp::object & raw)
{
  const Bytes bytes(raw);
  Reader r(bytes.data(), bytes.size());
  const long long stamp_ns = r.stamp_ns();
  const bp::object frame_id = steal(r.string());
  steal(r.string());  // child_frame_id: the base frame, which the robot model names
  const bp::object values = steal(r.doubles(kOdometryDoubles));
  return bp::make_tuple(stamp_ns, frame_id, part(values, 0, 3), part(values, 3, 4),
                        part(values, 43, 6));
}

}  // namespace ffm_cdr

#endif  // FFM_DYNAMICS_CORE_CPP_CDR_READER_HPP_
