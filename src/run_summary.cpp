// The end of a run's console output (Simulation::PrintRunSummary): a table of the crack measures
// and the water loss per output time, the peak memory per lattice point, and the paths of the
// files written.
#include <algorithm>
#include <cstdio>
#include <string>

#include "pdshrink/coupling.h"

namespace pdshrink {

PetscErrorCode Simulation::PrintRunSummary() const
{
  PetscFunctionBeginUser;
  if (!out_times_.empty()) {
    PetscCall(
      PetscPrintf(comm_, "Cracks and water loss per output time of this run (crack measures of docs/model.md §7; damaged: specimen points with D >= %g):\n", reports_.front().damage_threshold));
    PetscCall(PetscPrintf(comm_, "  %10s %11s %11s %11s %11s %11s %10s %9s %14s\n", "t [s]", "L_c [mm]", "A_c [mm2]", "V_c [mm3]", "w [um]", "L_c*w [mm2]", "broken", "damaged", "water loss [mm3]"));
    for (size_t k = 0; k < out_times_.size(); ++k) {
      const CrackMeasure &m = reports_[k].region[CRACK_TOTAL];
      PetscCall(PetscPrintf(comm_, "  %10.5g %11.5g %11.5g %11.5g %11.4g %11.5g %10lld %9lld %14.6g\n", out_times_[k], m.length, m.area, m.volume, 1e3 * m.width, m.length * m.width,
                            (long long)m.bonds, (long long)reports_[k].damaged_points, out_water_loss_[k]));
    }
  }
  {
    // Peak resident memory of each rank (getrusage), summed: the memory target is per lattice point,
    // all ranks together (shell points included: they are lattice points the run stores).
    double now, peak, v[2], all[2];
    ResidentMemory(&now, &peak);
    v[0] = v[1] = peak;
    PetscCallMPI(MPI_Allreduce(&v[0], &all[0], 1, MPI_DOUBLE, MPI_SUM, comm_));
    PetscCallMPI(MPI_Allreduce(&v[1], &all[1], 1, MPI_DOUBLE, MPI_MAX, comm_));
    const double bytes = all[0] * 1024.0 * 1024.0 / (double)std::max<PetscInt>(1, dom_.n_global);
    PetscCall(PetscPrintf(comm_, "Memory: peak %.1f MB summed over %d ranks (max %.1f MB per rank), %.0f bytes per lattice point (%" PetscInt_FMT " points)\n", all[0], dom_.size, all[1], bytes,
                          dom_.n_global));
  }
  if (mech_.Options().adr_local > 0)
    PetscCall(PetscPrintf(comm_, "ADR local solves (-mech_adr_local %" PetscInt_FMT "): %" PetscInt64_FMT " point solves in this run\n", mech_.Options().adr_local, mech_.NumLocalSolves()));
  if (mech_.Options().adr_remass > 0)
    PetscCall(PetscPrintf(comm_, "ADR lighter masses (-mech_adr_remass %g): %" PetscInt64_FMT " points in this run (counted per equilibrium)\n", mech_.Options().adr_remass, mech_.NumRemassed()));
  if (oopt_.enable) {
    // Every file of this run that exists now (rank 0 looks; the paths are the same on all ranks).
    const std::string base    = std::string(oopt_.dir) + "/" + oopt_.prefix;
    const std::string files[] = {out_.H5Path(), out_.XdmfPath(), out_.GridXdmfPath(), base + "_cracks.csv", base + "_checkpoint.h5"};
    const char *const what[]  = {"fields (HDF5)", "points view for ParaView (XDMF)", "lattice-box view for ParaView (XDMF)", "crack measures per output time", "checkpoint (-time_restart)"};
    PetscCall(PetscPrintf(comm_, "Files written:\n"));
    for (int k = 0; k < 5; ++k) {
      int exists = 0;
      if (!dom_.rank) {
        FILE *f = std::fopen(files[k].c_str(), "rb");
        exists  = f != nullptr;
        if (f) std::fclose(f);
      }
      if (exists) PetscCall(PetscPrintf(comm_, "  %-40s %s\n", files[k].c_str(), what[k]));
    }
  }
  PetscFunctionReturn(0);
}

} // namespace pdshrink
