// SPDX-License-Identifier: Apache-2.0
//
// Messages laid out and written as CDR bytes, the C++ side of ffm_dynamics/runtime/cdr_out.py
// (its _Layout): OMG XCDR version 1 in the host's byte order (what Fast CDR writes), a 4-byte
// encapsulation header, then the fields in order, each aligned to its own size (at most 8)
// counted from the end of the header; a string is a uint32 length counting its NUL, then its
// bytes; a sequence is a uint32 count, then its elements (an empty sequence of float64 has no
// padding before the next field). A message's layout is fixed by its strings and its array
// sizes, so it is made once, its constant parts written, and each tick writes its numbers at
// the offsets the layout kept. Padding bytes stay zero.

#ifndef FFM_DYNAMICS_CORE_CPP_CDR_WRITER_HPP_
#define FFM_DYNAMICS_CORE_CPP_CDR_WRITER_HPP_

#include <Eigen/Core>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace ffm_cdr
{

// A message's bytes, the encapsulation header included; offsets are into bytes().
class Layout
{
public:
  Layout()
  {
    const std::uint16_t one = 1;
    unsigned char low = 0;
    std::memcpy(&low, &one, 1);
    // Encapsulation id 00 01 (CDR_LE) or 00 00 (CDR_BE), then two option bytes.
    buf_ = {0, static_cast<char>(low == 1 ? 1 : 0), 0, 0};
  }

  // Reserve a primitive of `size` bytes, aligned to its size; its offset.
  std::size_t reserve(std::size_t size)
  {
    align(size);
    const std::size_t offset = buf_.size();
    buf_.resize(offset + size, 0);
    return offset;
  }

  // A sequence's length or a string's, written now.
  void count(std::uint32_t n) { put(reserve(4), n); }

  void string(const std::string & text)
  {
    count(static_cast<std::uint32_t>(text.size() + 1));
    buf_.insert(buf_.end(), text.begin(), text.end());
    buf_.push_back(0);
  }

  void strings(const std::vector<std::string> & texts)
  {
    count(static_cast<std::uint32_t>(texts.size()));
    for (const auto & text : texts) {
      string(text);
    }
  }

  // `n` float64 in a row (a fixed-size array: no length), aligned unless empty; their offset.
  std::size_t doubles(std::size_t n)
  {
    if (n > 0) {
      align(8);
    }
    const std::size_t offset = buf_.size();
    buf_.resize(offset + 8 * n, 0);
    return offset;
  }

  // A float64[] of `n`, its length written; the offset of its first element.
  std::size_t sequence(std::size_t n)
  {
    count(static_cast<std::uint32_t>(n));
    return doubles(n);
  }

  // An ffm_dynamics_msgs/Matrix (rows, cols, then row-major data), sizes written.
  std::size_t matrix(Eigen::Index rows, Eigen::Index cols)
  {
    count(static_cast<std::uint32_t>(rows));
    count(static_cast<std::uint32_t>(cols));
    return sequence(static_cast<std::size_t>(rows * cols));
  }

  // A header's stamp (reserved: sec int32, nanosec uint32) then its frame_id (written); the
  // stamp's offset.
  std::size_t header(const std::string & frame_id)
  {
    const std::size_t stamp = reserve(4);
    reserve(4);
    string(frame_id);
    return stamp;
  }

  template <typename T>
  void put(std::size_t offset, T value)
  {
    std::memcpy(buf_.data() + offset, &value, sizeof(T));
  }

  // `stamp_ns` [ns] as builtin_interfaces/Time (seconds rounded down, as divmod).
  void put_stamp(std::size_t offset, long long stamp_ns)
  {
    constexpr long long kNs = 1000000000LL;
    long long sec = stamp_ns / kNs, nanosec = stamp_ns % kNs;
    if (nanosec < 0) {
      nanosec += kNs;
      --sec;
    }
    put(offset, static_cast<std::int32_t>(sec));
    put(offset + 4, static_cast<std::uint32_t>(nanosec));
  }

  // A matrix's entries at `offset`, row-major.
  template <typename Derived>
  void put_matrix(std::size_t offset, const Eigen::MatrixBase<Derived> & m)
  {
    using RowMajor =
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    if (m.size() == 0) {
      return;
    }
    Eigen::Map<RowMajor>(reinterpret_cast<double *>(buf_.data() + offset), m.rows(), m.cols()) =
      m;
  }

  const std::vector<char> & bytes() const { return buf_; }

private:
  void align(std::size_t size)
  {
    const std::size_t pad = (size - (buf_.size() - 4) % size) % size;
    buf_.resize(buf_.size() + pad, 0);
  }

  std::vector<char> buf_;
};

}  // namespace ffm_cdr

#endif  // FFM_DYNAMICS_CORE_CPP_CDR_WRITER_HPP_
