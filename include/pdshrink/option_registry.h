#pragma once
/// Every option of the run with the value it uses (defaults included), recorded where it is read.
///
/// The PetscOptions{Real,Int,Bool,Enum,String,RealArray,EnumArray} macros are redefined below:
/// each reads the option exactly as PETSc's does and records "prefix+name" with the resolved
/// value, so the options database is read once and no second pass is needed. Scalars are recorded
/// as read (the default when not given); an array records the values given, or "" when not given:
/// the reader then records its resolved list with RecordOption (e.g. -time_outputs). Options that
/// PETSc objects read themselves (the flow KSP and PC) are recorded from the object after
/// *SetFromOptions. The output file stores the records (group /options). Include after the PETSc
/// headers (pdshrink/config.h includes it) in every file that reads options.
#include <petscsys.h>

#include <string>
#include <vector>

namespace pdshrink {

struct RecordedOptionValue {
  std::string name, value; // name without the leading '-' (e.g. "geom_dx")
};

/// Record (or overwrite: the last reading counts) one option: prefix (may be null) + name (its
/// leading '-' dropped) = value. Not collective.
void RecordOption(const char *prefix, const char *name, const std::string &value);
/// The recorded options in the order they were first read.
const std::vector<RecordedOptionValue> &RecordedOptions();
/// Rank 0's records, the same on every rank (for collective writes). Collective.
PetscErrorCode RecordedOptionsOfRank0(MPI_Comm comm, std::vector<RecordedOptionValue> *out);
/// A real as the shortest text that reads back to the same double ("0.3", "1e-08").
std::string OptionText(double v);
/// Values joined by ',' (reals by OptionText, enums by their names).
std::string OptionListText(const double *v, size_t n);
std::string OptionListText(const char *const *names, const int *v, size_t n);

PetscErrorCode RecordedReal(PetscOptionItems *o, const char *opt, const char *text, const char *man, PetscReal cur, PetscReal *v, PetscBool *set);
PetscErrorCode RecordedInt(PetscOptionItems *o, const char *opt, const char *text, const char *man, PetscInt cur, PetscInt *v, PetscBool *set);
PetscErrorCode RecordedBool(PetscOptionItems *o, const char *opt, const char *text, const char *man, PetscBool cur, PetscBool *v, PetscBool *set);
PetscErrorCode RecordedEnum(PetscOptionItems *o, const char *opt, const char *text, const char *man, const char *const *list, PetscEnum cur, PetscEnum *v, PetscBool *set);
PetscErrorCode RecordedString(PetscOptionItems *o, const char *opt, const char *text, const char *man, const char *cur, char *v, size_t len, PetscBool *set);
PetscErrorCode RecordedRealArray(PetscOptionItems *o, const char *opt, const char *text, const char *man, PetscReal *v, PetscInt *n, PetscBool *set);
PetscErrorCode RecordedEnumArray(PetscOptionItems *o, const char *opt, const char *text, const char *man, const char *const *list, PetscEnum *v, PetscInt *n, PetscBool *set);

} // namespace pdshrink

#undef PetscOptionsReal
#undef PetscOptionsInt
#undef PetscOptionsBool
#undef PetscOptionsEnum
#undef PetscOptionsString
#undef PetscOptionsRealArray
#undef PetscOptionsEnumArray
#define PetscOptionsReal(a, b, c, d, e, f)         pdshrink::RecordedReal(PetscOptionsObject, a, b, c, d, e, f)
#define PetscOptionsInt(a, b, c, d, e, f)          pdshrink::RecordedInt(PetscOptionsObject, a, b, c, d, e, f)
#define PetscOptionsBool(a, b, c, d, e, f)         pdshrink::RecordedBool(PetscOptionsObject, a, b, c, d, e, f)
#define PetscOptionsEnum(a, b, c, d, e, f, g)      pdshrink::RecordedEnum(PetscOptionsObject, a, b, c, d, e, f, g)
#define PetscOptionsString(a, b, c, d, e, f, g)    pdshrink::RecordedString(PetscOptionsObject, a, b, c, d, e, f, g)
#define PetscOptionsRealArray(a, b, c, d, e, f)    pdshrink::RecordedRealArray(PetscOptionsObject, a, b, c, d, e, f)
#define PetscOptionsEnumArray(a, b, c, d, e, f, g) pdshrink::RecordedEnumArray(PetscOptionsObject, a, b, c, d, e, f, g)
