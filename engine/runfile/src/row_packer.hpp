// The run writer's compressed frame rows, packed outside HDF5 (run_writer.cpp).
//
// A compressed series of the run file (docs/hdf5-schema.md) stores one frame per chunk through
// HDF5's shuffle and deflate filters. Through H5Dwrite HDF5 applies them on the calling thread,
// one series after another, with zlib: ~40-50 ms per frame of the paper's frame (20,669 nodes),
// while the run's threads wait. A RowPacker applies the same two filters itself (the shuffle's
// byte transposition, then a zlib-format deflate stream by libdeflate, ~2x faster than zlib at
// level 1), so that the series of a frame can be packed on the run's threads at once and written
// with H5Dwrite_chunk. The chunks are the ones the dataset's own pipeline describes: any HDF5
// reader (h5py, ParaView, the engine's reader) decodes them as before.
#pragma once

#include <hdf5.h>

#include <cstddef>
#include <memory>
#include <vector>

struct libdeflate_compressor;

namespace rubble::h5 {

// Whether H5Dwrite_chunk may write `dset`'s frames as packed by a RowPacker: one frame per
// chunk (chunk dims {1, row...}), the filters exactly shuffle then deflate, and the file type
// the memory type `mem_type` (byte for byte, so no conversion is skipped).
bool CanPackRows(hid_t dset, hid_t mem_type, const std::vector<hsize_t>& row);

class RowPacker {
 public:
  // Rows of `count` values of `value_bytes` bytes each, deflated at `level` (libdeflate's
  // levels, 1 the fastest). The buffers are allocated here, none by Pack.
  RowPacker(std::size_t value_bytes, std::size_t count, int level);
  ~RowPacker();
  RowPacker(const RowPacker&) = delete;
  RowPacker& operator=(const RowPacker&) = delete;

  // Shuffles and deflates one row (`count` x `value_bytes` bytes at `row`). Packers share
  // nothing: distinct packers may pack on distinct threads at once. False when the packed row
  // would not fit its buffer (it always does: the buffer has libdeflate's bound).
  bool Pack(const void* row);
  const unsigned char* data() const { return packed_.data(); }
  std::size_t size() const { return packed_size_; }
  const void* source() const { return source_; }  // the row packed last (nullptr: none)
  void Clear() { source_ = nullptr; }

 private:
  std::size_t value_bytes_, count_;
  std::vector<unsigned char> shuffled_, packed_;
  std::size_t packed_size_ = 0;
  const void* source_ = nullptr;
  libdeflate_compressor* compressor_ = nullptr;
};

}  // namespace rubble::h5
