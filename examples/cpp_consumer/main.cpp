// Transfers one reference blendshape onto a source mesh with the installed blendcore
// library, the way a Maya/Blender/Houdini plugin would link it.
//   blendcore_consumer SOURCE.obj REFERENCE_SHAPE.obj REFERENCE_NEUTRAL.obj [OUT.obj]
#include <blendcore/blendcore.hpp>

#include <cstdio>
#include <exception>

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s SOURCE REFERENCE_SHAPE REFERENCE_NEUTRAL [OUT]\n", argv[0]);
    return 2;
  }
  try {
    const blendcore::TriangleMesh source = blendcore::read_mesh(argv[1]);
    const blendcore::TriangleMesh shape = blendcore::read_mesh(argv[2]);
    const blendcore::TriangleMesh neutral = blendcore::read_mesh(argv[3]);

    // Plain Eigen::MatrixXd / MatrixXi work as inputs as well as blendcore's row-major types.
    const Eigen::MatrixXd V = source.V;
    const Eigen::MatrixXi F = source.F;
    const blendcore::StructureAwareTransfer solver(V, F, 1.0, blendcore::GradientWeighting::uniform);
    const Eigen::MatrixXd out = solver.transfer(shape.V, neutral.V);
    const Eigen::MatrixXd same = solver.transfer(neutral.V, neutral.V);

    const blendcore::TransferError e = blendcore::transfer_error(out, shape.V, V, F);
    const double neutral_drift = (same - V).cwiseAbs().maxCoeff();
    std::printf("blendcore %s: %ld vertices, %ld triangles, factor nnz %ld\n",
                BLENDCORE_VERSION_STRING, static_cast<long>(V.rows()),
                static_cast<long>(F.rows()), static_cast<long>(solver.factor_nonzeros()));
    std::printf("transfer error e = %.6g (distribution %.6g, gradient %.6g)\n", e.total,
                e.distribution, e.gradient);
    std::printf("neutral -> source max drift %.3g\n", neutral_drift);
    if (argc > 4) blendcore::write_mesh(argv[4], out, F);
    if (!(neutral_drift < 1e-8)) {
      std::fprintf(stderr, "transferring the neutral did not return the source\n");
      return 1;
    }
  } catch (const std::exception& error) {
    std::fprintf(stderr, "error: %s\n", error.what());
    return 1;
  }
  return 0;
}
