#pragma once
/// Small helpers shared by the benchmark programs of tools/.
#include <algorithm>
#include <vector>

namespace pdshrink {

/// The median of v (the upper one of an even count).
inline double Median(std::vector<double> v)
{
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

} // namespace pdshrink
