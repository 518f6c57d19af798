# The normals kernel as a C function, for kernels of other modules that call it without the GIL
# (``reliefkit.bake._kernels.prefetch``); the fused types are declared here, so ``_kernels.pyx`` uses them.

ctypedef fused real_in:
    float
    double

ctypedef fused real_out:
    float
    double

ctypedef fused index_t:
    int
    long long

cdef void angle_weighted_normals_into(
    const real_in[:, ::1] vertices, const index_t[:, ::1] faces, double[:, ::1] acc, real_out[:, ::1] out
) noexcept nogil
