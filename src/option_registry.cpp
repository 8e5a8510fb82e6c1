/// The registry of resolved options (pdshrink/option_registry.h).
#include <petscsys.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

// The PETSc macros stay PETSc's here: the wrappers call them.
#include "pdshrink/option_registry.h"
#undef PetscOptionsReal
#undef PetscOptionsInt
#undef PetscOptionsBool
#undef PetscOptionsEnum
#undef PetscOptionsString
#undef PetscOptionsRealArray
#undef PetscOptionsEnumArray

namespace pdshrink {

namespace {
std::vector<RecordedOptionValue> g_options;

void Record(const PetscOptionItems *o, const char *opt, const std::string &value) { RecordOption(o->prefix, opt, value); }
} // namespace

void RecordOption(const char *prefix, const char *name, const std::string &value)
{
  std::string full = prefix ? prefix : "";
  full += name[0] == '-' ? name + 1 : name;
  for (RecordedOptionValue &r : g_options)
    if (r.name == full) {
      r.value = value;
      return;
    }
  g_options.push_back({full, value});
}

const std::vector<RecordedOptionValue> &RecordedOptions() { return g_options; }

PetscErrorCode RecordedOptionsOfRank0(MPI_Comm comm, std::vector<RecordedOptionValue> *out)
{
  PetscMPIInt rank;
  std::string packed; // name NUL value NUL ...
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  if (!rank)
    for (const RecordedOptionValue &r : g_options) packed += r.name + '\0' + r.value + '\0';
  long long n = (long long)packed.size();
  PetscCallMPI(MPI_Bcast(&n, 1, MPI_LONG_LONG, 0, comm));
  packed.resize((size_t)n);
  if (n) PetscCallMPI(MPI_Bcast(&packed[0], (int)n, MPI_CHAR, 0, comm));
  out->clear();
  for (size_t p = 0; p < packed.size();) {
    const size_t a = packed.find('\0', p), b = packed.find('\0', a + 1);
    out->push_back({packed.substr(p, a - p), packed.substr(a + 1, b - a - 1)});
    p = b + 1;
  }
  PetscFunctionReturn(0);
}

std::string OptionText(double v)
{
  char s[40];
  for (int digits = 15; digits <= 17; ++digits) {
    std::snprintf(s, sizeof s, "%.*g", digits, v);
    if (std::strtod(s, nullptr) == v) break;
  }
  return s;
}

std::string OptionListText(const double *v, size_t n)
{
  std::string s;
  for (size_t i = 0; i < n; ++i) s += (i ? "," : "") + OptionText(v[i]);
  return s;
}

std::string OptionListText(const char *const *names, const int *v, size_t n)
{
  std::string s;
  for (size_t i = 0; i < n; ++i) s += std::string(i ? "," : "") + names[v[i]];
  return s;
}

PetscErrorCode RecordedReal(PetscOptionItems *o, const char *opt, const char *text, const char *man, PetscReal cur, PetscReal *v, PetscBool *set)
{
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsReal_Private(o, opt, text, man, cur, v, set));
  Record(o, opt, OptionText(*v));
  PetscFunctionReturn(0);
}

PetscErrorCode RecordedInt(PetscOptionItems *o, const char *opt, const char *text, const char *man, PetscInt cur, PetscInt *v, PetscBool *set)
{
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsInt_Private(o, opt, text, man, cur, v, set, PETSC_MIN_INT, PETSC_MAX_INT));
  Record(o, opt, std::to_string((long long)*v));
  PetscFunctionReturn(0);
}

PetscErrorCode RecordedBool(PetscOptionItems *o, const char *opt, const char *text, const char *man, PetscBool cur, PetscBool *v, PetscBool *set)
{
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsBool_Private(o, opt, text, man, cur, v, set));
  Record(o, opt, *v ? "true" : "false");
  PetscFunctionReturn(0);
}

PetscErrorCode RecordedEnum(PetscOptionItems *o, const char *opt, const char *text, const char *man, const char *const *list, PetscEnum cur, PetscEnum *v, PetscBool *set)
{
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsEnum_Private(o, opt, text, man, list, cur, v, set));
  Record(o, opt, list[(int)*v]);
  PetscFunctionReturn(0);
}

PetscErrorCode RecordedString(PetscOptionItems *o, const char *opt, const char *text, const char *man, const char *cur, char *v, size_t len, PetscBool *set)
{
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsString_Private(o, opt, text, man, cur, v, len, set));
  Record(o, opt, v);
  PetscFunctionReturn(0);
}

PetscErrorCode RecordedRealArray(PetscOptionItems *o, const char *opt, const char *text, const char *man, PetscReal *v, PetscInt *n, PetscBool *set)
{
  PetscBool given = PETSC_FALSE;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsRealArray_Private(o, opt, text, man, v, n, &given));
  if (set) *set = given;
  Record(o, opt, given ? OptionListText(v, (size_t)*n) : "");
  PetscFunctionReturn(0);
}

PetscErrorCode RecordedEnumArray(PetscOptionItems *o, const char *opt, const char *text, const char *man, const char *const *list, PetscEnum *v, PetscInt *n, PetscBool *set)
{
  PetscBool given = PETSC_FALSE;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsEnumArray_Private(o, opt, text, man, list, v, n, &given));
  if (set) *set = given;
  std::vector<int> idx(given ? (size_t)*n : 0);
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = (int)v[i];
  Record(o, opt, OptionListText(list, idx.data(), idx.size()));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
