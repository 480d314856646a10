// The neighbour grid: sorting the particles by the cells predict keyed, and
// gathering them into grid-order working arrays every substep.
#include "solver/solver_impl.h"

namespace arsim::solver {

GridView ParticleSolver::Impl::grid_view() const {
  return GridView{cell_start.data(), cell_end.data(), table_size - 1, 1.0f / h_kernel()};
}

// The table follows the particles present, not the capacity, so an almost
// empty solver clears an almost empty table (predict clears it). At least
// 2^9 entries: the neighbour loops rely on the 27 cells around a cell having
// distinct keys (grid.h).
void ParticleSolver::Impl::size_grid_table() {
  const uint32_t wanted = next_pow2(std::max<uint32_t>(1024u, 2u * uint32_t(n)));
  if (wanted == table_size) return;
  table_size = wanted;
  cell_start.resize(table_size);
  cell_end.resize(table_size);
}

// The particles sorted by the cells predict keyed (when sort), each cell's
// run in the sorted order found, and the particles gathered into grid order.
// rigid_frames: also turn the rigid particles' surface normals into world
// space for contacts between bodies.
void ParticleSolver::Impl::build_grid(bool sort, bool rigid_frames) {
  const ParticlesView particles = particles_view();
  int* first_of_cell = cell_start.data();
  int* end_of_cell = cell_end.data();
  if (sort) {
    ++launches;
    items += n;
    int key_bits = 0;
    while ((1u << key_bits) < table_size) ++key_bits;
    // The sort may swap the buffers with its scratch: keys and order are
    // read from the buffers after it.
    sort_pairs("grid_sort", keys, order, n, key_bits, sort_scratch);
  }
  // Each cell's run in the sorted order, and the particles gathered into it,
  // in one launch: both read only what the sort wrote.
  const uint32_t* cell_key = sort ? keys.data() : nullptr;
  const int count = n;
  const SortedParticles sorted = sorted_view();
  const SceneContacts contact = scene_contacts_view();
  const SortedSurface surface = sorted_surface();
  const BodiesView rigid = bodies_view();
  kernel("grid_gather", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    if (cell_key) {
      const uint32_t key = cell_key[k];
      if (k == 0 || cell_key[k - 1] != key) first_of_cell[key] = k;
      if (k == count - 1 || cell_key[k + 1] != key) end_of_cell[key] = k + 1;
    }
    contact.push[k] = 0.0f;
    contact.stabilised[k] = 0.0f;
    const int i = sorted.order[k];
    sorted.predicted[k] = particles.predicted[i];
    sorted.start[k] = particles.position[i];
    sorted.rest[k] = particles.rest[i];
    const uint32_t ph = particles.phase[i];
    sorted.phase[k] = ph;
    sorted.inverse_mass[k] = (ph & (kPhaseRetired | kPhaseAsleep)) ? 0.0f : particles.inverse_mass[i];
    sorted.material[k] = particles.material[i];
    sorted.rank[i] = k;
    if (rigid_frames && particles.body[i] >= 0) {
      surface.normal[k] = quat_to_mat(rigid.now[particles.body[i]].rotation) * particles.surface_normal[i];
      surface.depth[k] = particles.surface_depth[i];
      surface.open[k] = particles.surface_open[i];
      surface.body[k] = particles.body[i];
    }
  });
}

}  // namespace arsim::solver
