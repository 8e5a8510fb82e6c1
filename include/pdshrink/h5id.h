#pragma once
/// An HDF5 identifier closed when it goes out of scope, so every path of a reader or writer closes
/// what it opened (io.cpp, checkpoint.cpp).
#include <hdf5.h>

namespace pdshrink {

struct H5Id {
  hid_t id = -1;
  herr_t (*close)(hid_t);
  H5Id(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  ~H5Id()
  {
    if (id >= 0) close(id);
  }
  H5Id(const H5Id &)            = delete;
  H5Id &operator=(const H5Id &) = delete;
        operator hid_t() const { return id; }
  bool  ok() const { return id >= 0; }
};

} // namespace pdshrink
