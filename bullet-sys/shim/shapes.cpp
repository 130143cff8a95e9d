// shapes.cpp: collision shapes, created the way PyBullet creates them
// (margin 0.001 on every shape, implicit Z cylinders and capsules,
// hulls built from points then recalcLocalAabb + optimizeConvexHull).
#include "internal.hpp"

namespace bs {

// PyBullet's m_defaultCollisionMargin and gUrdfDefaultCollisionMargin.
constexpr btScalar kDefaultMargin = btScalar(0.001);

btCollisionShape* shape_at(const bs_world* w, int shape) {
    if (!w) throw invalid_arg("world is null");
    if (shape < 0 || size_t(shape) >= w->shapes.size() || !w->shapes[size_t(shape)])
        throw not_found("no collision shape with index " + std::to_string(shape));
    return w->shapes[size_t(shape)].get();
}

static int push_shape(bs_world* w, btCollisionShape* s) {
    s->setMargin(kDefaultMargin);
    w->shapes.emplace_back(s);
    return int(w->shapes.size() - 1);
}

static void check_positive(double v, const char* what) {
    if (!(v > 0.0) || v > 1e6) throw invalid_arg(std::string(what) + " must be positive and finite");
}

}  // namespace bs

extern "C" int bs_shape_box(bs_world* w, const double half_extents[3], int* out) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(half_extents, "half_extents");
        BS_CHECK_PTR(out, "out");
        for (int i = 0; i < 3; i++) bs::check_positive(half_extents[i], "box half extent");
        *out = bs::push_shape(w, new btBoxShape(bs::vec(half_extents)));
    })
}

extern "C" int bs_shape_sphere(bs_world* w, double radius, int* out) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(out, "out");
        bs::check_positive(radius, "sphere radius");
        *out = bs::push_shape(w, new btSphereShape(btScalar(radius)));
    })
}

extern "C" int bs_shape_cylinder_z(bs_world* w, double radius, double height, int* out) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(out, "out");
        bs::check_positive(radius, "cylinder radius");
        bs::check_positive(height, "cylinder height");
        btVector3 half = btVector3(btScalar(radius), btScalar(radius), btScalar(0.5 * height));
        *out = bs::push_shape(w, new btCylinderShapeZ(half));
    })
}

extern "C" int bs_shape_capsule_z(bs_world* w, double radius, double height, int* out) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(out, "out");
        bs::check_positive(radius, "capsule radius");
        if (!(height >= 0.0)) throw bs::invalid_arg("capsule height must be >= 0");
        *out = bs::push_shape(w, new btCapsuleShapeZ(btScalar(radius), btScalar(height)));
    })
}

extern "C" int bs_shape_convex_hull(bs_world* w, const double* pts, int n, int* out) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(pts, "points");
        BS_CHECK_PTR(out, "out");
        if (n < 4) throw bs::invalid_arg("a convex hull needs at least 4 points, got " + std::to_string(n));
        auto* hull = new btConvexHullShape();
        hull->setMargin(bs::kDefaultMargin);
        for (int i = 0; i < n; i++) {
            const double* p = pts + 3 * i;
            if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
                delete hull;
                throw bs::invalid_arg("hull point " + std::to_string(i) + " is not finite");
            }
            hull->addPoint(bs::vec(p), false);
        }
        hull->recalcLocalAabb();
        hull->optimizeConvexHull();
        *out = bs::push_shape(w, hull);
    })
}

extern "C" int bs_shape_plane(bs_world* w, const double normal[3], double constant, int* out) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(normal, "normal");
        BS_CHECK_PTR(out, "out");
        btVector3 n = bs::vec(normal);
        if (n.length2() < btScalar(1e-12)) throw bs::invalid_arg("plane normal has zero length");
        *out = bs::push_shape(w, new btStaticPlaneShape(n, btScalar(constant)));
    })
}

extern "C" int bs_shape_compound(bs_world* w, int* out) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(out, "out");
        *out = bs::push_shape(w, new btCompoundShape());
    })
}

extern "C" int bs_shape_compound_add(bs_world* w, int compound, int child, const double local_pose[7]) {
    BS_GUARD({
        BS_CHECK_PTR(local_pose, "local_pose");
        btCollisionShape* c = bs::shape_at(w, compound);
        if (c->getShapeType() != COMPOUND_SHAPE_PROXYTYPE)
            throw bs::invalid_arg("shape " + std::to_string(compound) + " is not a compound");
        if (child == compound) throw bs::invalid_arg("a compound cannot contain itself");
        btCollisionShape* ch = bs::shape_at(w, child);
        if (ch->getShapeType() == STATIC_PLANE_PROXYTYPE)
            throw bs::invalid_arg("a static plane cannot be a compound child");
        static_cast<btCompoundShape*>(c)->addChildShape(bs::pose(local_pose), ch);
    })
}

extern "C" int bs_shape_remove(bs_world* w, int shape) {
    BS_GUARD({
        btCollisionShape* s = bs::shape_at(w, shape);
        for (auto& b : w->bodies)
            if (b && b->getCollisionShape() == s) throw bs::invalid_arg("shape " + std::to_string(shape) + " is used by a body");
        for (auto& m : w->multibodies)
            if (m)
                for (auto& c : m->colliders)
                    if (c->getCollisionShape() == s)
                        throw bs::invalid_arg("shape " + std::to_string(shape) + " is used by a multibody");
        for (auto& other : w->shapes) {
            if (!other || other->getShapeType() != COMPOUND_SHAPE_PROXYTYPE) continue;
            auto* c = static_cast<btCompoundShape*>(other.get());
            for (int i = 0; i < c->getNumChildShapes(); i++)
                if (c->getChildShape(i) == s)
                    throw bs::invalid_arg("shape " + std::to_string(shape) + " is a child of a compound");
        }
        w->shapes[size_t(shape)].reset();
    })
}

extern "C" int bs_shape_set_margin(bs_world* w, int shape, double margin) {
    BS_GUARD({
        if (!(margin >= 0.0)) throw bs::invalid_arg("margin must be >= 0");
        bs::shape_at(w, shape)->setMargin(btScalar(margin));
    })
}

extern "C" int bs_shape_margin(const bs_world* w, int shape, double* out) {
    BS_GUARD({
        BS_CHECK_PTR(out, "out");
        *out = double(bs::shape_at(w, shape)->getMargin());
    })
}

extern "C" int bs_shape_local_inertia(const bs_world* w, int shape, double mass, double out[3]) {
    BS_GUARD({
        BS_CHECK_PTR(out, "out");
        btVector3 inertia(0, 0, 0);
        btCollisionShape* s = bs::shape_at(w, shape);
        if (mass != 0.0 && s->getShapeType() != STATIC_PLANE_PROXYTYPE)
            s->calculateLocalInertia(btScalar(mass), inertia);
        bs::put(inertia, out);
    })
}

extern "C" int bs_shape_aabb(const bs_world* w, int shape, double out_min[3], double out_max[3]) {
    BS_GUARD({
        BS_CHECK_PTR(out_min, "out_min");
        BS_CHECK_PTR(out_max, "out_max");
        btTransform id;
        id.setIdentity();
        btVector3 lo, hi;
        bs::shape_at(w, shape)->getAabb(id, lo, hi);
        bs::put(lo, out_min);
        bs::put(hi, out_max);
    })
}
