#pragma once
/// The mechanics kernels (pure math over raw arrays): the bond force and sweeps (kernels_bond.h),
/// adaptive dynamic relaxation (kernels_adr.h), bond breaking (kernels_break.h) and the
/// deterministic sums (ddsum.h). Include the one a file needs; this header includes them all.
#include "pdshrink/kernels_adr.h"
#include "pdshrink/kernels_bond.h"
#include "pdshrink/kernels_break.h"
