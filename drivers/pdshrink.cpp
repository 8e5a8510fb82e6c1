static const char help[] = "pdshrink: drying-shrinkage cracking of concrete at the meso scale with a coupled 3D\n"
                           "hydro-mechanical bond-based peridynamic model.\n\n"
                           "Flow (paste points, liquid pressure P [MPa], p_c = -P):\n"
                           "  dW(P)/dt = sum_j kappa g k_r (P_j - P_i)/|xi| V_j beta_j - alpha S dtheta/dt,\n"
                           "  kappa = 6k/(pi mu delta^4), van Genuchten S(p_c), Mualem k_r.\n"
                           "Mechanics (bond-based PD, quasi-static by adaptive dynamic relaxation):\n"
                           "  f_ij = c g psi (s - s*) e V_j beta_j,  s* = alpha gamma (S_i P_i + S_j P_j)/2,\n"
                           "  a bond breaks when s - s* >= s0.\n"
                           "Units: mm, s, N, MPa, tonne/mm^3.\n\n"
                           "Runs:\n"
                           "  mpirun -n 2 pdshrink                              built-in default scene\n"
                           "  mpirun -n 2 pdshrink -options_file inputs/FILE    a scene from inputs/\n"
                           "  pdshrink -help                                    every option with unit and range\n"
                           "  mpirun -n 2 pdshrink -log_view                    time per phase\n"
                           "Every option's default is the built-in default scene (inputs/default.opts); an options file\n"
                           "or the command line overrides it option by option.\n"
                           "Exit codes: 0 finished (or stopped by a signal or -time_stop_after after writing a checkpoint),\n"
                           "  1 error (one line 'pdshrink: error: ...'), 128+N stopped by signal N during set-up (mpirun reports 1).\n\n";

#include <hdf5.h>
#include <limits.h>
#include <unistd.h>

#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <set>
#include <string>

#include "pdshrink/app.h"

namespace {
bool Rank0() // before MPI is up: the launcher's rank variable
{
  const char *r = std::getenv("OMPI_COMM_WORLD_RANK");
  if (!r) r = std::getenv("PMI_RANK");
  return !r || !std::strcmp(r, "0");
}

bool g_rank0 = true; // set from MPI_Comm_rank once MPI is up

int Fail(const char *fmt, ...)
{
  if (g_rank0) {
    va_list ap;
    va_start(ap, fmt);
    std::fputs("pdshrink: error: ", stderr);
    std::vfprintf(stderr, fmt, ap);
    std::fputc('\n', stderr);
    va_end(ap);
    std::fflush(stderr);
  }
  return 1;
}

/// An error found before PETSc is up, on every rank alike: rank 0 has printed it before any rank
/// exits (mpirun aborts the job at the first non-zero exit, killing a rank that has not printed).
int FailCollective()
{
  MPI_Barrier(MPI_COMM_WORLD);
  MPI_Finalize();
  return 1;
}

/// An options file that cannot be read, or that includes itself (directly or not), would abort
/// or overflow the stack inside PetscInitialize: check every file and its -options_file lines.
int CheckOptionsFile(const char *opt, const char *path, std::set<std::string> *open, int depth)
{
  if (access(path, R_OK)) return Fail("%s '%s' cannot be read", opt, path);
  char real[PATH_MAX];
  if (!realpath(path, real)) return Fail("%s '%s' cannot be read", opt, path);
  if (open->count(real)) return Fail("%s '%s' includes itself (through -options_file)", opt, path);
  if (depth > 16) return Fail("%s '%s': options files nested more than 16 deep", opt, path);
  open->insert(real);
  std::ifstream in(path);
  std::string   tok, prev;
  while (in >> tok) {
    if (tok[0] == '#') {
      std::getline(in, tok);
      prev.clear();
      continue;
    }
    if (prev == "-options_file" || prev == "-options_file_yaml" || prev == "options_file:" || prev == "options_file_yaml:")
      if (CheckOptionsFile(prev.c_str(), tok.c_str(), open, depth + 1)) return 1;
    prev = tok;
  }
  open->erase(real);
  return 0;
}

/// The first message of an error inside PetscInitialize (malformed options or YAML file), kept to
/// print as one line instead of PETSc's traceback.
char           g_init_error[512] = "";
int            g_init_lines      = 0;
PetscErrorCode CaptureErrorPrintf(const char format[], ...)
{
  char    line[256];
  va_list ap;
  va_start(ap, format);
  std::vsnprintf(line, sizeof line, format, ap);
  va_end(ap);
  // PETSc writes a separator, the error class, the message, then a "See https://" line, the
  // version, the command line and the stack: keep the class and the message.
  if (std::strstr(line, "See https://") || std::strstr(line, "See http://")) g_init_lines = 99;
  if (++g_init_lines <= 3 && !std::strstr(line, "----")) {
    if (char *nl = std::strchr(line, '\n')) *nl = 0;
    const size_t len = std::strlen(g_init_error);
    std::snprintf(g_init_error + len, sizeof g_init_error - len, "%s%s", len ? ": " : "", line);
  }
  return 0;
}
} // namespace

int main(int argc, char **argv)
{
  pdshrink::InstallSetupStopHandlers(Rank0() ? 0 : 1);
  // MPI before PETSc, so that the checks below fail on all ranks together (PETSc then leaves
  // MPI_Finalize to this program).
  MPI_Init(&argc, &argv);
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  g_rank0 = rank == 0;
  std::string scene;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "-options_file") || !std::strcmp(argv[i], "-options_file_yaml")) {
      if (i + 1 >= argc) return Fail("%s needs a file name", argv[i]), FailCollective();
      std::set<std::string> open;
      if (CheckOptionsFile(argv[i], argv[i + 1], &open, 0)) return FailCollective();
      scene += scene.empty() ? "options file " : ", then options file ";
      scene += argv[++i];
    }
  }
  int n_cmd = 0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "-options_file") || !std::strcmp(argv[i], "-options_file_yaml")) ++i;
    else if (argv[i][0] == '-' && argv[i][1] && !(argv[i][1] >= '0' && argv[i][1] <= '9') && argv[i][1] != '.') ++n_cmd;
  }
  if (scene.empty()) scene = n_cmd ? "the built-in default scene" : "the built-in default scene (no options given)";
  else scene += " over the built-in default scene";
  if (n_cmd) scene += ", then " + std::to_string(n_cmd) + " command-line option" + (n_cmd > 1 ? "s" : "");

  // Malformed options files fail inside PetscInitialize: one line, not PETSc's traceback.
  PetscErrorCode (*printf_default)(const char[], ...) = PetscErrorPrintf;
  PetscErrorPrintf                                    = CaptureErrorPrintf;
  PetscErrorCode ierr                                 = PetscInitialize(&argc, &argv, nullptr, help);
  PetscErrorPrintf                                    = printf_default;
  if (ierr) return Fail("cannot read the options: %s", g_init_error[0] ? g_init_error : "PetscInitialize failed");
  PetscPushErrorHandler(pdshrink::ErrorHandler, nullptr);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); // no HDF5-DIAG stacks: the calls are checked and reported in one line
  ierr = pdshrink::Run(PETSC_COMM_WORLD, scene.c_str());
  // One PetscFinalize on every path (the run's objects are destroyed inside Run).
  const PetscErrorCode fin = PetscFinalize();
  MPI_Finalize();
  return ierr || fin ? 1 : 0;
}
