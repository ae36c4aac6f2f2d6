// vessel-bench table1: paper Table 1, the time per update of the three models (issue 4).
// vessel-bench stable-dt: the largest stable time step of each model and integrator.
//
//   vessel-bench table1 [--json FILE] [--updates N] [--dt S] [--integrator NAME] [--data DIR]
//                       [--no-aorta] [--aorta PACKAGE] [--model NAME] [--load NAME]
//                       [--trace CSV] [--cg-tolerance R] [--cg-force-tolerance MN] [--warm-start] [--surface-patch]
//                       [--block-jacobi] [--compare-preconditioners] [--cg-product NAME] [--assemble-from N]
//                       [--relinearize F]
//   vessel-bench stable-dt [--json FILE] [--seconds S] [--model NAME]
// --model/--load time only those rows; --trace writes every timed update (wall and thread CPU
// time, CG iterations, MM substeps), which shows where the p90 comes from; the --cg-* flags
// override the solver settings for experiments (the table uses the scenes' defaults).
//
// An update is one runtime::step() call of dt (default 1 ms, a haptic rate) with the load held
// from the first update on; its time is the wall-clock time of that call (the displacements:
// forces, integration, and for the MM-Model the surface reconstruction). The loads are the
// paper's: LF(f) is f mN on one surface point, GF(f) is f mN spread over 10 points
// (runtime/scenes.h). One core: nothing here is threaded.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <iterator>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/error.h"
#include "runtime/deformable_centerline.h"
#include "runtime/integrator.h"
#include "runtime/scenes.h"
#include "runtime/step.h"
#include "tools/bench_aorta.h"
#include "tools/bench_registry.h"
#include "tools/bench_util.h"

namespace vessel::bench {
namespace {

using runtime::Inputs;
using runtime::Model;
using runtime::ModelKind;
using runtime::State;

// Paper Table 1 (ms per update, Pentium IV 2.8 GHz): rows LF(10) .. GF(400), columns surface
// mass-spring, volume mass-spring, MM-Model.
constexpr double kPaperMs[5][3] = {{1.281, 6.437, 1.266},
                                   {1.265, 6.422, 1.375},
                                   {1.406, 7.282, 0.455},
                                   {1.657, 9.297, 0.470},
                                   {2.093, 15.281, 0.541}};
constexpr ModelKind kModels[3] = {ModelKind::surface_ms, ModelKind::volume_ms, ModelKind::mm};

struct Row {
  std::string load;
  ModelKind model;
  double median_us = 0, p90_us = 0, cpu_median_us = 0;
  int updates = 0;
  double point_mm = 0, section_mm = 0;  // response of the loaded point / its cross-section
  int64_t resets = 0;
  double cg_per_update = 0;
  int64_t relinearizations = 0, lagged_steps = 0;  // ModelOptions::relinearize_fraction
};

struct VesselTable {
  std::string vessel;  // "artificial" or "aorta"
  int surface_points = 0, tets = 0, tet_nodes = 0;
  std::vector<Row> rows;
};

// Optional per-update trace (--trace FILE): one CSV line per timed update.
struct TraceSink {
  std::string text;
  bool on = false;
};
TraceSink& trace_sink() {
  static TraceSink sink;
  return sink;
}

Row time_updates(const Model& model, ModelKind kind, const runtime::scenes::Table1Load& load, int updates, double dt) {
  State state = runtime::make_state(model);
  Inputs inputs;
  inputs.model = kind;
  runtime::scenes::apply_load(model, load, inputs);
  std::vector<double> wall(static_cast<size_t>(updates)), cpu(static_cast<size_t>(updates));
  TraceSink& trace = trace_sink();
  for (int i = 0; i < updates; ++i) {
    const int64_t cg0 = state.stats.cg_iterations;
    const int64_t sub0 = state.mm.substeps;
    const double c0 = thread_cpu_us();
    const auto t0 = std::chrono::steady_clock::now();
    runtime::step(model, state, inputs, dt);
    const auto t1 = std::chrono::steady_clock::now();
    cpu[size_t(i)] = thread_cpu_us() - c0;
    wall[size_t(i)] = std::chrono::duration<double, std::micro>(t1 - t0).count();
    if (trace.on) {
      char line[160];
      std::snprintf(line, sizeof line, "%s,%s,%d,%.2f,%.2f,%lld,%lld\n", load.name, runtime::model_kind_name(kind), i,
                    wall[size_t(i)], cpu[size_t(i)], static_cast<long long>(state.stats.cg_iterations - cg0),
                    static_cast<long long>(state.mm.substeps - sub0));
      trace.text += line;
    }
  }
  Row row;
  row.load = load.name;
  row.model = kind;
  row.updates = updates;
  row.median_us = percentile(wall, 0.5);
  row.p90_us = percentile(wall, 0.9);
  row.cpu_median_us = percentile(cpu, 0.5);
  const auto response = runtime::scenes::load_response(model, state.surface, runtime::scenes::load_vertices(model, load.points));
  row.point_mm = response.point_displacement;
  row.section_mm = response.ring_displacement;
  row.resets = state.stats.node_resets + (kind == ModelKind::mm ? state.mm.guard_resets : 0);
  row.cg_per_update = double(state.stats.cg_iterations) / updates;
  row.relinearizations = state.stats.relinearizations;
  row.lagged_steps = state.stats.lagged_steps;
  return row;
}

struct RowFilter {
  std::string model, load;  // empty = all
  bool keeps(const char* load_name, ModelKind kind) const {
    return (model.empty() || model == runtime::model_kind_name(kind)) && (load.empty() || load == load_name);
  }
};
RowFilter& row_filter() {
  static RowFilter filter;
  return filter;
}

VesselTable run_table(const std::string& vessel, const Model& model, int tets, int tet_nodes, int updates, double dt) {
  VesselTable table;
  table.vessel = vessel;
  table.surface_points = model.nvert;
  table.tets = tets;
  table.tet_nodes = tet_nodes;
  for (const auto& load : runtime::scenes::table1_loads())
    for (const ModelKind kind : kModels) {
      if (!row_filter().keeps(load.name, kind)) continue;
      if (!model.has(kind)) {
        std::fprintf(stderr, "  %s: %s is not built for this vessel, skipped\n", vessel.c_str(), runtime::model_kind_name(kind));
        continue;
      }
      table.rows.push_back(time_updates(model, kind, load, updates, dt));
      std::fprintf(stderr, "  %s %s %s: median %.1f us\n", vessel.c_str(), load.name, runtime::model_kind_name(kind),
                   table.rows.back().median_us);
    }
  return table;
}

// --compare-preconditioners: the mass-spring rows with the two-level CG preconditioner (the
// default) and with block Jacobi alone, timed in this process one after the other for each
// load and model, so that both see the same machine state (runtime/coarse_correction.h).
struct PreconditionerPair {
  std::string vessel;
  Row two_level, block_jacobi;
};
std::vector<PreconditionerPair> compare_preconditioners(const std::string& vessel, const Model& two_level,
                                                        const Model& block_jacobi, int updates, double dt) {
  std::vector<PreconditionerPair> out;
  for (const auto& load : runtime::scenes::table1_loads())
    for (const ModelKind kind : {ModelKind::surface_ms, ModelKind::volume_ms}) {
      if (!row_filter().keeps(load.name, kind) || !two_level.has(kind)) continue;
      PreconditionerPair pair{vessel, time_updates(two_level, kind, load, updates, dt),
                              time_updates(block_jacobi, kind, load, updates, dt)};
      std::fprintf(stderr, "  %s %s %s: two-level %.1f us, block Jacobi %.1f us (CPU)\n", vessel.c_str(), load.name,
                   runtime::model_kind_name(kind), pair.two_level.cpu_median_us, pair.block_jacobi.cpu_median_us);
      out.push_back(std::move(pair));
    }
  return out;
}

void print_preconditioners(const std::vector<PreconditionerPair>& pairs) {
  if (pairs.empty()) return;
  std::printf("\n### CG preconditioner, the same process: two-level (default) against block Jacobi alone\n\n");
  std::printf("Median thread CPU µs per update (p90 wall), CG iterations per update, block Jacobi / two-level time, "
              "and the responses (loaded point, mm).\n\n");
  std::printf("| vessel | load | model | two-level | CG | block Jacobi | CG | × | response two-level / block Jacobi |\n");
  std::printf("|---|---|---|---:|---:|---:|---:|---:|---|\n");
  for (const PreconditionerPair& p : pairs)
    std::printf("| %s | %s | %s | %.1f (%.0f) | %.1f | %.1f (%.0f) | %.1f | %.2f | %.4f / %.4f |\n", p.vessel.c_str(),
                p.two_level.load.c_str(), runtime::model_kind_name(p.two_level.model), p.two_level.cpu_median_us,
                p.two_level.p90_us, p.two_level.cg_per_update, p.block_jacobi.cpu_median_us, p.block_jacobi.p90_us,
                p.block_jacobi.cg_per_update, p.block_jacobi.cpu_median_us / p.two_level.cpu_median_us,
                p.two_level.point_mm, p.block_jacobi.point_mm);
}

const Row* find_row(const VesselTable& t, const std::string& load, ModelKind kind) {
  for (const Row& r : t.rows)
    if (r.load == load && r.model == kind) return &r;
  return nullptr;
}

void print_markdown(const VesselTable& t, double dt, const std::string& integrator) {
  std::printf("\n### %s vessel: %d surface points, %d tets (%d tet nodes); dt %.3g ms, %s\n\n", t.vessel.c_str(),
              t.surface_points, t.tets, t.tet_nodes, dt * 1e3, integrator.c_str());
  std::printf("Median wall time per update in µs (p90), the paper's figure in ms and the speed-up paper/ours.\n\n");
  std::printf("| load | surface-ms | paper | × | volume-ms | paper | × | mm | paper | × |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  const auto& loads = runtime::scenes::table1_loads();
  for (size_t l = 0; l < loads.size(); ++l) {
    std::printf("| %s", loads[l].name);
    for (int m = 0; m < 3; ++m) {
      const Row* r = find_row(t, loads[l].name, kModels[m]);
      if (!r) {
        std::printf(" | – | %.3f | – ", kPaperMs[l][m]);
        continue;
      }
      std::printf(" | %.1f (%.1f) | %.3f | %.0f", r->median_us, r->p90_us, kPaperMs[l][m], kPaperMs[l][m] * 1e3 / r->median_us);
    }
    std::printf(" |\n");
  }
  std::printf("\nResponse after the timed updates (loaded point / its cross-section, mm), CG iterations per update:\n\n");
  std::printf("| load | surface-ms | volume-ms | mm |\n|---|---|---|---|\n");
  for (const auto& load : loads) {
    std::printf("| %s", load.name);
    for (const ModelKind kind : kModels) {
      const Row* r = find_row(t, load.name, kind);
      if (!r) std::printf(" | –");
      else std::printf(" | %.2f / %.2f, %.1f CG%s", r->point_mm, r->section_mm, r->cg_per_update, r->resets ? ", RESETS" : "");
    }
    std::printf(" |\n");
  }
  // Thread CPU time is what our code used; wall time also holds preemption by other processes.
  std::printf("\nMedian thread CPU time per update, µs (less disturbed by other processes than wall time):\n\n");
  std::printf("| load | surface-ms | volume-ms | mm |\n|---|---:|---:|---:|\n");
  for (const auto& load : loads) {
    std::printf("| %s", load.name);
    for (const ModelKind kind : kModels) {
      const Row* r = find_row(t, load.name, kind);
      if (!r) std::printf(" | –");
      else std::printf(" | %.1f", r->cpu_median_us);
    }
    std::printf(" |\n");
  }
  // The paper: the MM-Model's time does not grow with the force.
  const Row* mm100 = find_row(t, "GF(100)", ModelKind::mm);
  const Row* mm400 = find_row(t, "GF(400)", ModelKind::mm);
  const Row* s100 = find_row(t, "GF(100)", ModelKind::surface_ms);
  const Row* s400 = find_row(t, "GF(400)", ModelKind::surface_ms);
  if (mm100 && mm400 && s100 && s400)
    std::printf("\nGF(400)/GF(100) time: mm %.2f (paper %.2f), surface-ms %.2f (paper %.2f).\n",
                mm400->median_us / mm100->median_us, 0.541 / 0.455, s400->median_us / s100->median_us, 2.093 / 1.406);
}

// One clause per goal whose rows were measured (--model and --load may leave some out).
void print_goals(const VesselTable& t) {
  struct Goal {
    const char* name;
    ModelKind model;
    char load_kind;  // 'G' or 'L'; 0 for any load
    double limit_us;
    double worst_us = -1;  // worst median over the loads; < 0 when no row was measured
  };
  Goal goals[] = {{"MM-Model GF", ModelKind::mm, 'G', 10},
                  {"surface-ms", ModelKind::surface_ms, 0, 30},
                  {"MM-Model LF", ModelKind::mm, 'L', 30},
                  {"volume-ms", ModelKind::volume_ms, 0, 250}};
  for (const Row& r : t.rows)
    for (Goal& g : goals)
      if (r.model == g.model && (g.load_kind == 0 || r.load[0] == g.load_kind)) g.worst_us = std::max(g.worst_us, r.median_us);
  std::string line;
  for (const Goal& g : goals) {
    if (g.worst_us < 0) continue;
    char clause[160];
    std::snprintf(clause, sizeof clause, "%s%s <= %.0f us: %.1f us, %s", line.empty() ? "" : "; ", g.name, g.limit_us,
                  g.worst_us, g.worst_us <= g.limit_us ? "met" : "NOT met");
    line += clause;
  }
  if (!line.empty()) std::printf("\nGoals (%s, worst median over the loads): %s.\n", t.vessel.c_str(), line.c_str());
}

nlohmann::json table_json(const VesselTable& t) {
  nlohmann::json rows = nlohmann::json::array();
  for (const Row& r : t.rows)
    rows.push_back({{"load", r.load}, {"model", runtime::model_kind_name(r.model)}, {"median_us", r.median_us},
                    {"p90_us", r.p90_us}, {"updates", r.updates}});
  return {{"vessel", t.vessel}, {"surface_points", t.surface_points}, {"tets", t.tets}, {"rows", rows}};
}

nlohmann::json details_json(const VesselTable& t) {
  nlohmann::json rows = nlohmann::json::array();
  for (const Row& r : t.rows)
    rows.push_back({{"load", r.load}, {"model", runtime::model_kind_name(r.model)}, {"cpu_median_us", r.cpu_median_us},
                    {"point_displacement_mm", r.point_mm}, {"section_displacement_mm", r.section_mm},
                    {"cg_iterations_per_update", r.cg_per_update}, {"guard_resets", r.resets},
                    {"relinearizations", r.relinearizations}, {"lagged_steps", r.lagged_steps}});
  return {{"vessel", t.vessel}, {"tet_nodes", t.tet_nodes}, {"rows", rows}};
}

runtime::Integrator parse_integrator(const std::string& name) {
  if (name == "implicit-euler") return runtime::Integrator::implicit_euler;
  if (name == "semi-implicit-euler") return runtime::Integrator::semi_implicit_euler;
  throw InputError("", "--integrator", "unknown integrator '" + name + "' (implicit-euler, semi-implicit-euler)");
}

int run_table1(int argc, char** argv) {
  CLI::App app{"vessel-bench table1: paper Table 1, time per update of each model"};
  std::string json_path, integrator = "implicit-euler", aorta_package;
  std::string data_dir = VESSEL_BENCH_SHARED_DATA_DIR;
  int updates = 1000, substeps = 1;
  double dt = 1e-3;
  bool no_aorta = false;
  app.add_option("--json", json_path, "write the full figures as JSON");
  app.add_option("--updates", updates, "timed updates per row (>= 1000 for the table)")->check(CLI::Range(1, 10000000));
  app.add_option("--dt", dt, "time step of an update, s")->check(CLI::Range(1e-7, 1.0));
  app.add_option("--integrator", integrator, "implicit-euler or semi-implicit-euler");
  app.add_option("--substeps", substeps, "integrator substeps per update")->check(CLI::Range(1, 100000));
  app.add_option("--data", data_dir, "folder holding vmtk/aorta-surface.stl");
  app.add_option("--aorta", aorta_package, "use this aorta package instead of prepping the STL");
  app.add_flag("--no-aorta", no_aorta, "only the artificial vessel");
  std::string trace_path;
  double cg_tolerance = -1, cg_force_tolerance = -1;
  bool warm_start = false;
  app.add_option("--cg-tolerance", cg_tolerance, "implicit Euler: relative CG tolerance (default: the scenes')");
  app.add_option("--cg-force-tolerance", cg_force_tolerance, "implicit Euler: RMS residual force per node, mN (default: the scenes')");
  app.add_flag("--warm-start", warm_start, "implicit Euler: start CG from the previous step's solution instead of zero");
  bool surface_patch = false, block_jacobi = false, compare = false;
  app.add_flag("--compare-preconditioners", compare,
               "also time the surface and volume rows with block Jacobi alone, in this process, beside the two-level default");
  app.add_flag("--block-jacobi", block_jacobi,
               "implicit Euler: block-Jacobi CG preconditioner only, without the coarse correction (the default before session 7)");
  app.add_flag("--surface-patch", surface_patch,
               "surface-ms: step only the moving patch (ModelOptions::surface_local_patch; default: the full surface, the paper's baseline)");
  std::string cg_product;
  int assemble_from = -1;
  app.add_option("--cg-product", cg_product,
                 "implicit Euler: CG product automatic, matrix-free or assembled (ModelOptions::cg_product)");
  app.add_option("--assemble-from", assemble_from,
                 "implicit Euler: fill the assembled matrix at this CG iteration (ModelOptions::cg_assemble_from_iteration)");
  double relinearize = -1;
  app.add_option("--relinearize", relinearize,
                 "implicit Euler: keep the linearisation while every node is within this fraction of the mean rest "
                 "spring length of its position then (ModelOptions::relinearize_fraction; 0 = every step)")->check(CLI::Range(0.0, 1e3));
  app.add_option("--model", row_filter().model, "only this model (surface-ms, volume-ms, mm)");
  app.add_option("--load", row_filter().load, "only this load, e.g. GF(400)");
  app.add_option("--trace", trace_path, "write every timed update as CSV (load,model,update,wall_us,cpu_us,cg,mm_substeps)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    runtime::ModelOptions options = runtime::scenes::scene_model_options();
    options.integrator = parse_integrator(integrator);
    options.substeps = substeps;
    trace_sink().on = !trace_path.empty();
    if (cg_tolerance >= 0) options.cg_tolerance = cg_tolerance;
    if (cg_force_tolerance >= 0) options.cg_force_tolerance_mN = cg_force_tolerance;
    if (warm_start) options.cg_warm_start = true;
    if (block_jacobi) options.cg_coarse_correction = false;
    if (!cg_product.empty()) options.cg_product = parse_cg_product(cg_product);
    if (assemble_from >= 0) options.cg_assemble_from_iteration = assemble_from;
    if (relinearize >= 0) options.relinearize_fraction = relinearize;
    options.surface_local_patch.enabled = surface_patch;
    std::vector<VesselTable> tables;

    std::fprintf(stderr, "artificial vessel (datasets::paper_artificial_vessel, ring-tube tets)...\n");
    const Package artificial = runtime::scenes::artificial_vessel_package();
    const Model model = runtime::build_model(artificial, options, "paper-artificial");
    tables.push_back(run_table("artificial", model, int(artificial.tet_mesh->tets.rows()),
                               int(artificial.tet_mesh->nodes.rows()), updates, dt));
    runtime::ModelOptions jacobi_options = options;
    jacobi_options.cg_coarse_correction = false;
    jacobi_options.build_mm = false;
    std::vector<PreconditionerPair> pairs;
    if (compare && options.cg_coarse_correction) {
      const Model jacobi = runtime::build_model(artificial, jacobi_options, "paper-artificial");
      pairs = compare_preconditioners("artificial", model, jacobi, updates, dt);
    }

    std::string aorta_note;
    if (!no_aorta) {
      AortaSource source = load_aorta(aorta_package, data_dir, "aorta");
      std::optional<Package>& aorta = source.package;
      if (!source.skipped.empty()) aorta_note = "skipped: " + source.skipped;
      if (aorta) {
        const Model aorta_model = runtime::build_model(*aorta, options, "aorta");
        const int tets = aorta->tet_mesh ? int(aorta->tet_mesh->tets.rows()) : 0;
        const int nodes = aorta->tet_mesh ? int(aorta->tet_mesh->nodes.rows()) : 0;
        tables.push_back(run_table("aorta", aorta_model, tets, nodes, updates, dt));
        if (compare && options.cg_coarse_correction) {
          const Model jacobi = runtime::build_model(*aorta, jacobi_options, "aorta");
          for (PreconditionerPair& p : compare_preconditioners("aorta", aorta_model, jacobi, updates, dt))
            pairs.push_back(std::move(p));
        }
      }
      if (!aorta_note.empty()) std::fprintf(stderr, "aorta table %s\n", aorta_note.c_str());
    }

    const double load = load_average();
    std::printf("## Table 1 (paper section 4) on this machine\n\nOne core, Release; 1-minute load average %.2f "
                "(other processes share the 2 cores: medians are upper bounds).\n",
                load);
    for (const VesselTable& t : tables) {
      print_markdown(t, dt, integrator);
      print_goals(t);
    }
    if (!aorta_note.empty()) std::printf("\n### aorta: %s\n", aorta_note.c_str());
    print_preconditioners(pairs);

    if (!trace_path.empty())
      write_file_atomically(trace_path, "load,model,update,wall_us,cpu_us,cg_iterations,mm_substeps\n" + trace_sink().text);
    if (!json_path.empty()) {
      nlohmann::json out;
      out["tables"] = nlohmann::json::array();
      out["details"] = nlohmann::json::array();
      for (const VesselTable& t : tables) {
        out["tables"].push_back(table_json(t));
        out["details"].push_back(details_json(t));
      }
      out["preconditioners"] = nlohmann::json::array();
      for (const PreconditionerPair& p : pairs)
        out["preconditioners"].push_back({{"vessel", p.vessel}, {"load", p.two_level.load},
                                          {"model", runtime::model_kind_name(p.two_level.model)},
                                          {"two_level_cpu_median_us", p.two_level.cpu_median_us},
                                          {"two_level_cg_per_update", p.two_level.cg_per_update},
                                          {"block_jacobi_cpu_median_us", p.block_jacobi.cpu_median_us},
                                          {"block_jacobi_cg_per_update", p.block_jacobi.cg_per_update},
                                          {"two_level_point_mm", p.two_level.point_mm},
                                          {"block_jacobi_point_mm", p.block_jacobi.point_mm}});
      out["settings"] = {{"dt_s", dt}, {"integrator", integrator}, {"substeps", substeps}, {"updates", updates},
                         {"load_average_1min", load}, {"paper_ms", kPaperMs}, {"aorta", aorta_note.empty() ? "ok" : aorta_note}};
      write_file_atomically(json_path, out.dump(2) + "\n");
      std::fprintf(stderr, "wrote %s\n", json_path.c_str());
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vessel-bench table1: %s\n", e.what());
    return 1;
  }
}

// ---- stable-dt --------------------------------------------------------------------------

// One trial: GF(400) for `seconds` of simulated time at step dt. Stable when nothing becomes
// non-finite, the guard never fires, and the energy never exceeds twice the work the load can
// do at the largest displacement seen (a bounded, non-growing response). Returns nullptr when
// stable, otherwise which of the three failed.
const char* unstable_at(const Model& model, ModelKind kind, double dt, double seconds) {
  State state = runtime::make_state(model);
  Inputs inputs;
  inputs.model = kind;
  const auto& load = runtime::scenes::table1_loads().back();
  runtime::scenes::apply_load(model, load, inputs);
  const int steps = std::max(50, int(std::ceil(seconds / dt)));
  double largest = 0;
  for (int i = 0; i < steps; ++i) {
    runtime::step(model, state, inputs, dt);
    if (!state.surface.allFinite()) return "non-finite surface";
    largest = std::max(largest, (state.surface - model.surface_rest).rowwise().norm().maxCoeff());
    if (state.stats.node_resets > 0 || (kind == ModelKind::mm && state.mm.guard_resets > 0)) return "guard reset";
    if (i % 10 != 0) continue;
    // The MM-Model's load acts on its centerline, whose energy is the bounded one.
    double energy;
    if (kind == ModelKind::mm) {
      energy = runtime::centerline_energy(*model.mm, state.mm).total();
    } else {
      const auto& st = kind == ModelKind::surface_ms ? state.surface_ms : state.volume_ms;
      const auto& sys = kind == ModelKind::surface_ms ? model.surface_ms->system : model.volume_ms->system;
      energy = runtime::mass_spring_energy(sys, st).total();
    }
    if (!(energy <= 2.0 * load.force_mN * largest + 1e-9)) return "energy above twice the load's work";
  }
  return nullptr;
}

struct StableDt {
  double dt = 0;                  // largest stable step found, s (0: none in the range)
  double unstable_dt = 0;         // smallest unstable step found, s (0: none in the range)
  const char* reason = nullptr;   // why unstable_dt failed
};

// Largest stable dt in [lo, hi] by bisection in log(dt) (assumes one threshold).
StableDt largest_stable_dt(const Model& model, ModelKind kind, double lo, double hi, double seconds) {
  StableDt r;
  const char* why = unstable_at(model, kind, hi, seconds);
  if (!why) return {hi, 0, nullptr};
  r.unstable_dt = hi;
  r.reason = why;
  why = unstable_at(model, kind, lo, seconds);
  if (why) return {0, lo, why};
  for (int k = 0; k < 14; ++k) {
    const double mid = std::sqrt(lo * hi);
    why = unstable_at(model, kind, mid, seconds);
    if (why) {
      hi = mid;
      r.unstable_dt = mid;
      r.reason = why;
    } else {
      lo = mid;
    }
  }
  r.dt = lo;
  return r;
}

int run_stable_dt(int argc, char** argv) {
  CLI::App app{"vessel-bench stable-dt: largest stable time step of each model and integrator (GF(400), artificial vessel)"};
  std::string json_path;
  double seconds = 0.2;
  app.add_option("--json", json_path, "write the figures as JSON");
  app.add_option("--seconds", seconds, "simulated time of each trial, s");
  std::string only_model;
  app.add_option("--model", only_model, "only this model (surface-ms, volume-ms, mm)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    const Package artificial = runtime::scenes::artificial_vessel_package();
    nlohmann::json rows = nlohmann::json::array();
    std::printf("## Largest stable time step (artificial vessel, GF(400), %.2f s per trial, searched in [1e-6, 1] s)\n\n", seconds);
    std::printf("| model | integrator | spring/hinge damping | largest stable dt |\n|---|---|---|---:|\n");
    const double lo = 1e-6, hi = 1.0;
    // Mass-spring models: the integrator of their nodes, with and without the scene's Rayleigh
    // beta. The MM-Model: the integrator of its centerline (runtime/mm_model.h), which carries
    // GF(400); its local surface part keeps the default and sleeps under a global load.
    struct Variant {
      const char* integrator;
      bool stiffness_damping;  // the scene's Rayleigh beta on springs and hinges, or none
      void (*apply)(runtime::ModelOptions&);
    };
    const Variant mass_spring_variants[] = {
        {"implicit-euler", true, [](runtime::ModelOptions& o) { o.integrator = runtime::Integrator::implicit_euler; }},
        {"semi-implicit-euler", true,
         [](runtime::ModelOptions& o) { o.integrator = runtime::Integrator::semi_implicit_euler; }},
        {"semi-implicit-euler", false,
         [](runtime::ModelOptions& o) { o.integrator = runtime::Integrator::semi_implicit_euler; }}};
    const Variant mm_variants[] = {
        {"centerline implicit (BDF2)", true,
         [](runtime::ModelOptions& o) { o.mm.centerline_integrator = runtime::CenterlineIntegrator::implicit_euler; }},
        // Without MMOptions::max_implicit_step_s: one linearised step per call, however long.
        {"centerline implicit (BDF2), one step per call", true,
         [](runtime::ModelOptions& o) {
           o.mm.centerline_integrator = runtime::CenterlineIntegrator::implicit_euler;
           o.mm.max_implicit_step_s = 0.0;
         }},
        {"centerline substepped explicit", true, [](runtime::ModelOptions& o) {
           o.mm.centerline_integrator = runtime::CenterlineIntegrator::substepped_explicit;
         }}};
    for (const ModelKind kind : kModels) {
      if (!only_model.empty() && only_model != runtime::model_kind_name(kind)) continue;
      const bool mm = kind == ModelKind::mm;
      const Variant* variants = mm ? mm_variants : mass_spring_variants;
      const size_t nvariant = mm ? std::size(mm_variants) : std::size(mass_spring_variants);
      for (size_t vi = 0; vi < nvariant; ++vi) {
        const Variant& variant = variants[vi];
        runtime::ModelOptions options = runtime::scenes::scene_model_options();
        variant.apply(options);
        if (!variant.stiffness_damping) options.stiffness_damping_s = 0.0;
        const Model model = runtime::build_model(artificial, options, "paper-artificial");
        if (!model.has(kind)) continue;
        const StableDt found = largest_stable_dt(model, kind, lo, hi, seconds);
        const double dt = found.dt;
        char buffer[160];
        if (dt >= hi)
          std::snprintf(buffer, sizeof buffer, ">= %g s (top of the search)", hi);
        else if (dt <= 0)
          std::snprintf(buffer, sizeof buffer, "< %g s (%s)", lo, found.reason);
        else
          std::snprintf(buffer, sizeof buffer, "%.3g s (at %.3g s: %s)", dt, found.unstable_dt, found.reason);
        char damping[64];
        std::snprintf(damping, sizeof damping, mm ? "-" : "beta = %g s", options.stiffness_damping_s);
        std::printf("| %s | %s | %s | %s |\n", runtime::model_kind_name(kind), variant.integrator, damping,
                    buffer);
        std::fflush(stdout);
        rows.push_back({{"model", runtime::model_kind_name(kind)}, {"integrator", variant.integrator},
                        {"stiffness_damping_s", mm ? nlohmann::json(nullptr) : nlohmann::json(options.stiffness_damping_s)},
                        {"largest_stable_dt_s", dt},
                        {"smallest_unstable_dt_s", found.unstable_dt > 0 ? nlohmann::json(found.unstable_dt) : nlohmann::json(nullptr)},
                        {"unstable_because", found.reason ? nlohmann::json(found.reason) : nlohmann::json(nullptr)},
                        {"search_low_s", lo}, {"search_high_s", hi}});
      }
    }
    if (!json_path.empty()) write_file_atomically(json_path, nlohmann::json({{"stable_dt", rows}, {"trial_seconds", seconds}}).dump(2) + "\n");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vessel-bench stable-dt: %s\n", e.what());
    return 1;
  }
}

}  // namespace

VESSEL_BENCH_COMMAND(table1, "Table 1 of the paper: time per update of the three models (issue 4)", run_table1)
VESSEL_BENCH_COMMAND_NAMED(stable_dt, "stable-dt", "largest stable time step of each model and integrator", run_stable_dt)

}  // namespace vessel::bench
