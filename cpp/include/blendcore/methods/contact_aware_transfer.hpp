// blendcore/methods/contact_aware_transfer.hpp — Saito 2013, "Smooth contact-aware facial blendshapes
// transfer": deformation transfer (deformation_transfer.hpp) plus
//   * virtual triangles spanning the openings (eyes, mouth): each opening loop is zipped
//     upper chain to lower chain (boundary_loops.hpp) and the virtual triangles' deformation
//     gradients are transferred like real ones, so an opening that the reference narrows or
//     closes narrows or closes on the source too;
//   * contact rows: for contacts (vertex i touching point p of triangle t, contact_detection.hpp)
//     found in the given `contact_shapes` — e.g. eyeBlink_L/R, mouthClose, where lids and
//     lips meet in front of the loops, not on them — the offset x_i − p(x) is asked to equal
//     σR (r_i − p(r)), the reference's offset carried by the similarity σR that takes the
//     neutral's offset n_i − p(n) to the source's s_i − p(s). Where the reference touches,
//     the target is 0; for the neutral it is the source's own offset;
//   * a Laplacian smoothness term on the displacement, ||L (x − s) − L (r − n)||², L the
//     source's uniform graph Laplacian: it damps the high-frequency crumpling of plain
//     deformation transfer and vanishes for the neutral and for self-transfer.
// Energy: E_DT + w_v E_virtual + w_c E_contact + w_L E_laplacian; contact and Laplacian rows are
// divided by the source's mean edge length so that the weights are dimensionless.
// Every term is linear with weights fixed at construction, so the normal matrix is factorized
// once and all blendshapes are one multi-column solve; translation is fixed as in
// DeformationTransfer. Without a correspondence the source and the reference share their
// topology (same vertex count and triangles): contacts and Laplacian targets are
// vertex-to-vertex.
//
// Through a Correspondence (Saito across topologies; correspondence/correspondence.hpp), the
// work happens in the reference frame (the source mapped by the inverse similarity, the result
// mapped back) and every reference quantity is carried onto the source's own elements:
//   * real triangles take the gradient of the reference triangle under their centroid
//     (chosen through the correspondence, see deformation_transfer.hpp; Q = I where the
//     reference does not cover them);
//   * the openings are the SOURCE's own loops (find_openings on the source), and their virtual
//     triangles take the gradient of the same triangle spanned by the corresponding reference
//     points, sample(n_r) -> sample(r);
//   * contacts are found on the reference (exactly as for the same topology) and carried over:
//     each touching reference vertex to the source vertex whose point on the reference is
//     nearest to it (a choice of the correspondence alone, not of the source's coordinates),
//     the touched point to the source surface point under its fitted position
//     (normal-compatible, so a lid maps to the same lid); their targets use sample(r);
//   * the Laplacian target is L(s + w ⊙ sample(r − n_r)), w the coverage falloff;
//   * source vertices farther than falloff_band from the covered region are anchored at rest.
//
// Sources without holes (issue 20: lids and lips joined by triangles, MediaPipe; lids that run
// into the socket, MakeHuman). The reference's own openings (find_openings on the reference)
// are known; those that no opening of the source matches (no source loop whose points on the
// reference are centred within half the loop's radius of it) are closed over on the source.
// They are zipped into the REFERENCE's virtual triangles (span_opening on the neutral, those
// of quality >= min_virtual_quality), and then:
//   * uncovered source vertices within one fitted edge of those virtual triangles (and no more
//     than a quarter edge farther from them than from the real surface) are the opening's
//     interior: they sample the reference on the virtual triangle and count as covered (the
//     fit leaves the source's lid and lip margins uncovered where they meet the reference's
//     loops);
//   * each closed-over loop is carried onto the source's vertices (each loop vertex to the
//     covered source vertex whose point on the reference is nearest) and becomes an opening of
//     the source like its own loops: its virtual triangles close the lids whether the source
//     joins them or runs them on into a socket (openings() lists it after the source's own);
//   * a covered source triangle whose corners do not share a reference triangle and whose
//     centroid on the reference is closer, by a tenth of a reference edge, to a virtual
//     triangle than to the real surface "bridges" the opening: it takes the deformation
//     gradient of its own corners' points on the reference, sample(n_r) -> sample(r), as a
//     virtual triangle does (the reference virtual triangle's gradient where that triangle is a
//     sliver), so it collapses as the reference's opening closes instead of holding the lids
//     apart with some lid triangle's gradient (or Q = I); a carried virtual triangle that is a
//     bridging triangle is not added twice;
//   * uncovered source triangles near a closed-over opening (a socket behind the lid margin, a
//     mouth bag behind the lips, within four fitted edges) take the gradient from the rest to
//     the Laplacian's goal s + w ⊙ sample(r − n), w the falloff: the socket follows the margin
//     it hangs from, as the uncovered surface around the face does, instead of keeping its
//     shape (Q = I) against it. (Until 2026-12 the goal's motion also faded with the depth
//     behind the opening: the mouth bag then sheared against the opening jaw and flipped 2–3x
//     the reference's triangles on jawOpen and mouthSmile_L, docs/contact_without_holes.md);
//   * contacts are carried onto real (non-bridging) source triangles only, so a lid's contact
//     lands on the other lid, not on the triangles joining the two.
// A source that has all the reference's openings is transferred exactly as before (nothing is
// closed over, bit for bit); bridge_openings = false turns all of this off. closed_openings()
// and bridged_faces() say what was bridged. docs/contact_without_holes.md has the measurements.
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include "blendcore/correspondence/correspondence.hpp"
#include "blendcore/geometry/contact_detection.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

struct ContactAwareOptions {
  /// Opening loops (vertex indices); nullopt: find_openings(source_V, source_F). Through a
  /// correspondence, the reference's closed-over openings are carried and appended (see above).
  std::optional<std::vector<std::vector<int>>> openings;
  double virtual_weight = 1.0;
  double contact_weight = 10.0;
  double laplacian_weight = 0.1;
  /// For find_contacts on the contact shapes; 0: defaults (0.1 and 0.5 mean edge lengths).
  double contact_distance = 0.0;
  double min_separation = 0.0;
  /// Virtual triangles whose quality (double area / longest edge²) on the source or on the
  /// reference neutral is below this are dropped (slivers at the corners of an opening).
  double min_virtual_quality = 0.01;
  /// Through a correspondence only: the distance (source units) over which motion fades to zero
  /// beyond the covered region; 0 picks a tenth of the fitted reference's bounding-box diagonal.
  double falloff_band = 0.0;
  /// Through a correspondence only: bridge the reference's openings that the source has closed
  /// over (see above). Has no effect where the source has every opening the reference has.
  bool bridge_openings = true;
};

class ContactAwareTransfer {
 public:
  /// source_V n by 3, source_F m by 3; reference_neutral n by 3 and reference_F equal to
  /// source_F; contact_shapes: contact_shape_count reference blendshapes stacked
  /// ((count·n) by 3) in which contacts are detected (count 0: no contact rows).
  ContactAwareTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                       const VerticesRef& reference_neutral, const FacesRef& reference_F,
                       const VerticesRef& contact_shapes, Index contact_shape_count,
                       const ContactAwareOptions& options = {});
  /// Any topology, through `correspondence` (fitted from this source to this reference):
  /// reference_neutral n_r by 3 with reference_F (the triangles it was fitted to);
  /// contact_shapes (count·n_r) by 3 reference blendshapes. Openings are the source's own.
  ContactAwareTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                       const VerticesRef& reference_neutral, const FacesRef& reference_F,
                       const VerticesRef& contact_shapes, Index contact_shape_count,
                       const Correspondence& correspondence,
                       const ContactAwareOptions& options = {});
  /// The same without contact shapes (no contact rows): virtual triangles and Laplacian only.
  ContactAwareTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                       const VerticesRef& reference_neutral, const FacesRef& reference_F,
                       const ContactAwareOptions& options = {});
  ~ContactAwareTransfer();
  ContactAwareTransfer(ContactAwareTransfer&&) noexcept;
  ContactAwareTransfer& operator=(ContactAwareTransfer&&) noexcept;
  ContactAwareTransfer(const ContactAwareTransfer&) = delete;
  ContactAwareTransfer& operator=(const ContactAwareTransfer&) = delete;

  Vertices transfer(const VerticesRef& reference_V) const;
  Vertices transfer_many(const VerticesRef& references, Index shape_count) const;

  Index vertex_count() const;
  Index face_count() const;
  const Vertices& source_vertices() const;
  const std::vector<std::vector<int>>& openings() const;
  /// The virtual triangles kept (k by 3).
  const Faces& virtual_faces() const;
  /// Through a correspondence: the source triangles that bridge a reference opening the source
  /// has closed over (they take the reference's virtual triangles' gradients), increasing.
  const std::vector<int>& bridged_faces() const;
  /// The reference's openings that the source lacks (loops of reference vertex indices).
  const std::vector<std::vector<int>>& closed_openings() const;
  /// The contacts found in the contact shapes (one per vertex, the closest over all shapes), on
  /// the SOURCE (vertex and triangle indices of the source; carried over through a
  /// correspondence).
  const Contacts& contacts() const;
  /// The correspondence it transfers through, or null for the same topology.
  const Correspondence* correspondence() const;
  /// Source vertices held at their rest position (far from the covered region).
  const std::vector<int>& anchors() const;
  const ContactAwareOptions& options() const;
  int component_count() const;
  Index system_size() const;
  Index factor_nonzeros() const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
  void build(const VerticesRef& source_V, const FacesRef& source_F,
             const VerticesRef& reference_neutral, const FacesRef& reference_F,
             const VerticesRef& contact_shapes, Index contact_shape_count,
             const Correspondence* correspondence, const ContactAwareOptions& options);
};

}  // namespace blendcore
