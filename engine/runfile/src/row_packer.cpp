// RowPacker (row_packer.hpp): HDF5's shuffle and deflate filters applied outside HDF5.
#include "row_packer.hpp"

#include <libdeflate.h>

#include <cstring>
#include <new>

namespace rubble::h5 {

namespace {

template <std::size_t kBytes>
void ShuffleFixed(const unsigned char* in, std::size_t count, unsigned char* out) {
  for (std::size_t i = 0; i < count; ++i) {
    const unsigned char* v = in + i * kBytes;
    for (std::size_t j = 0; j < kBytes; ++j) out[j * count + i] = v[j];
  }
}

// HDF5's shuffle filter on `count` values of `value_bytes` bytes: byte j of value i goes to
// out[j * count + i] (H5Z_filter_shuffle; one-byte values and single values are copied).
void ShuffleBytes(const unsigned char* in, std::size_t value_bytes, std::size_t count,
                  unsigned char* out) {
  if (value_bytes <= 1 || count <= 1) {  // as H5Z_filter_shuffle: nothing to transpose
    if (value_bytes * count > 0) std::memcpy(out, in, value_bytes * count);
    return;
  }
  switch (value_bytes) {
    case 8:
      ShuffleFixed<8>(in, count, out);
      return;
    case 4:
      ShuffleFixed<4>(in, count, out);
      return;
    default:
      for (std::size_t i = 0; i < count; ++i) {
        for (std::size_t j = 0; j < value_bytes; ++j) {
          out[j * count + i] = in[i * value_bytes + j];
        }
      }
  }
}

}  // namespace

bool CanPackRows(hid_t dset, hid_t mem_type, const std::vector<hsize_t>& row) {
  const hid_t dcpl = H5Dget_create_plist(dset);
  if (dcpl < 0) return false;
  bool ok = H5Pget_layout(dcpl) == H5D_CHUNKED;
  const int rank = static_cast<int>(row.size()) + 1;
  std::vector<hsize_t> chunk(static_cast<std::size_t>(rank), 0);
  ok = ok && H5Pget_chunk(dcpl, rank, chunk.data()) == rank && chunk[0] == 1;
  for (std::size_t i = 0; ok && i < row.size(); ++i) ok = chunk[i + 1] == row[i];
  ok = ok && H5Pget_nfilters(dcpl) == 2;
  const H5Z_filter_t want[2] = {H5Z_FILTER_SHUFFLE, H5Z_FILTER_DEFLATE};
  for (unsigned k = 0; ok && k < 2; ++k) {
    unsigned flags = 0, filter_config = 0;
    unsigned values[8];
    std::size_t num_values = 8;
    ok =
        H5Pget_filter2(dcpl, k, &flags, &num_values, values, 0, nullptr, &filter_config) == want[k];
  }
  H5Pclose(dcpl);
  if (!ok) return false;
  const hid_t type = H5Dget_type(dset);
  if (type < 0) return false;
  ok = H5Tequal(type, mem_type) > 0;
  H5Tclose(type);
  return ok;
}

RowPacker::RowPacker(std::size_t value_bytes, std::size_t count, int level)
    : value_bytes_(value_bytes), count_(count), compressor_(libdeflate_alloc_compressor(level)) {
  if (compressor_ == nullptr) throw std::bad_alloc();
  shuffled_.resize(value_bytes * count);
  packed_.resize(libdeflate_zlib_compress_bound(compressor_, value_bytes * count));
}

RowPacker::~RowPacker() { libdeflate_free_compressor(compressor_); }

bool RowPacker::Pack(const void* row) {
  const std::size_t bytes = value_bytes_ * count_;
  ShuffleBytes(static_cast<const unsigned char*>(row), value_bytes_, count_, shuffled_.data());
  packed_size_ = libdeflate_zlib_compress(compressor_, shuffled_.data(), bytes, packed_.data(),
                                          packed_.size());
  source_ = packed_size_ > 0 ? row : nullptr;
  return packed_size_ > 0;
}

}  // namespace rubble::h5
