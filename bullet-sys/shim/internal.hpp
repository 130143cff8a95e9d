// internal.hpp: the C++ side of the shim, shared by its translation units.
// Owns the bs_world layout, the handle tables and the error plumbing. Nothing
// here is visible to Rust: bs.h is the only public face.
#pragma once

#include "bs.h"

#include <btBulletDynamicsCommon.h>
#include <BulletCollision/BroadphaseCollision/btDbvtBroadphase.h>
#include <BulletCollision/CollisionShapes/btConvexHullShape.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace bs {

// Collision objects carry (kind, body, link) in their user indices.
constexpr int KIND_RIGID = 0;
constexpr int KIND_MULTIBODY = 1;

void set_error(const std::string& msg);
void clear_error();

struct invalid_arg : std::runtime_error {
    using std::runtime_error::runtime_error;
};
struct not_found : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// PyBullet's MyOverlapFilterCallback in mode B3_FILTER_GROUPAMASKB_OR_GROUPBMASKA.
struct OverlapFilter : public btOverlapFilterCallback {
    bool use_or = true;
    bool needBroadphaseCollision(btBroadphaseProxy* p0, btBroadphaseProxy* p1) const override {
        bool a = (p0->m_collisionFilterGroup & p1->m_collisionFilterMask) != 0;
        bool b = (p1->m_collisionFilterGroup & p0->m_collisionFilterMask) != 0;
        return use_or ? (a || b) : (a && b);
    }
};

struct MultiBodySlot {
    std::unique_ptr<btMultiBody> body;
    std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders;  // base + links that have one
    std::vector<std::unique_ptr<btMultiBodyConstraint>> constraints;  // limits, then motors
    std::vector<btMultiBodyJointMotor*> motors;                       // per link, null when none
    std::vector<double> lower, upper;                                 // per link
    bool finalized = false;
};

}  // namespace bs

struct bs_world {
    bs_world_params params;
    std::unique_ptr<btDefaultCollisionConfiguration> config;
    std::unique_ptr<btCollisionDispatcher> dispatcher;
    std::unique_ptr<btHashedOverlappingPairCache> pair_cache;
    bs::OverlapFilter filter;
    std::unique_ptr<btDbvtBroadphase> broadphase;
    std::unique_ptr<btMultiBodyConstraintSolver> solver;
    std::unique_ptr<btMultiBodyDynamicsWorld> world;
    std::vector<std::unique_ptr<btCollisionShape>> shapes;
    std::vector<std::unique_ptr<btRigidBody>> bodies;        // null after removal
    std::vector<std::unique_ptr<bs::MultiBodySlot>> multibodies;  // null after removal
    long long steps = 0;
    btAlignedObjectArray<btScalar> scratch_r;
    btAlignedObjectArray<btVector3> scratch_v;
    btAlignedObjectArray<btQuaternion> scratch_q;
    btAlignedObjectArray<btVector3> scratch_m;
};

namespace bs {

inline btVector3 vec(const double* v) { return btVector3(btScalar(v[0]), btScalar(v[1]), btScalar(v[2])); }
inline void put(const btVector3& v, double* out) {
    out[0] = double(v.x());
    out[1] = double(v.y());
    out[2] = double(v.z());
}
inline btTransform pose(const double* p) {
    btQuaternion q = btQuaternion(btScalar(p[3]), btScalar(p[4]), btScalar(p[5]), btScalar(p[6]));
    if (q.length2() < btScalar(1e-12)) throw invalid_arg("pose quaternion has zero length");
    q.normalize();
    return btTransform(q, vec(p));
}
inline void put_pose(const btTransform& t, double* out) {
    put(t.getOrigin(), out);
    btQuaternion q = t.getRotation();
    out[3] = double(q.x());
    out[4] = double(q.y());
    out[5] = double(q.z());
    out[6] = double(q.w());
}

btCollisionShape* shape_at(const bs_world* w, int shape);
btRigidBody* body_at(const bs_world* w, int body);
MultiBodySlot* mb_at(const bs_world* w, int mb);
void apply_material(btCollisionObject* co, const bs_material* m);
void refresh_after_reset(bs_world* w, btMultiBody* body);
// Resolves a collision object from (kind, body, link).
btCollisionObject* object_at(const bs_world* w, int kind, int body, int link);
// Reads (kind, body, link) back from a collision object.
void identify(const btCollisionObject* co, int* kind, int* body, int* link);

}  // namespace bs

// Wraps a body so no C++ exception crosses into C; records the message.
#define BS_GUARD(...)                                    \
    try {                                                 \
        bs::clear_error();                                \
        __VA_ARGS__ return BS_OK;                         \
    } catch (const bs::invalid_arg& e) {                  \
        bs::set_error(e.what());                          \
        return BS_ERR_INVALID;                            \
    } catch (const bs::not_found& e) {                    \
        bs::set_error(e.what());                          \
        return BS_ERR_NOT_FOUND;                          \
    } catch (const std::exception& e) {                   \
        bs::set_error(e.what());                          \
        return BS_ERR_EXCEPTION;                          \
    } catch (...) {                                       \
        bs::set_error("unknown C++ exception");           \
        return BS_ERR_EXCEPTION;                          \
    }

#define BS_CHECK_PTR(p, name) \
    if (!(p)) throw bs::invalid_arg(std::string(name) + " is null")
