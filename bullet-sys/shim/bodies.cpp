// bodies.cpp: rigid bodies (static, dynamic, kinematic) built as PyBullet's
// createMultiBody(useMaximalCoordinates=True) builds them (MyMultiBodyCreator::
// allocateRigidBody: no motion state, sleeping thresholds sqrt(0.05), never
// deactivated), contact materials (URDF2Bullet processContactParameters),
// and the (kind, body, link) identity of every collision object.
#include "internal.hpp"

namespace bs {

btRigidBody* body_at(const bs_world* w, int body) {
    if (!w) throw invalid_arg("world is null");
    if (body < 0 || size_t(body) >= w->bodies.size() || !w->bodies[size_t(body)])
        throw not_found("no rigid body with index " + std::to_string(body));
    return w->bodies[size_t(body)].get();
}

void apply_material(btCollisionObject* co, const bs_material* m) {
    if (!m) return;
    if (!(m->lateral_friction >= 0.0)) throw invalid_arg("lateral_friction must be >= 0");
    if (!(m->rolling_friction >= 0.0)) throw invalid_arg("rolling_friction must be >= 0");
    if (!(m->spinning_friction >= 0.0)) throw invalid_arg("spinning_friction must be >= 0");
    if (!(m->restitution >= 0.0)) throw invalid_arg("restitution must be >= 0");
    co->setFriction(btScalar(m->lateral_friction));
    co->setRollingFriction(btScalar(m->rolling_friction));
    co->setSpinningFriction(btScalar(m->spinning_friction));
    co->setRestitution(btScalar(m->restitution));
    if (m->contact_stiffness > 0.0) {
        co->setContactStiffnessAndDamping(btScalar(m->contact_stiffness), btScalar(m->contact_damping));
    }
    if (m->friction_anchor) {
        co->setCollisionFlags(co->getCollisionFlags() | btCollisionObject::CF_HAS_FRICTION_ANCHOR);
    }
}

void identify(const btCollisionObject* co, int* kind, int* body, int* link) {
    *kind = co->getUserIndex();
    *body = co->getUserIndex2();
    *link = co->getUserIndex3();
}

btCollisionObject* object_at(const bs_world* w, int kind, int body, int link) {
    if (kind == KIND_RIGID) return body_at(w, body);
    if (kind == KIND_MULTIBODY) {
        MultiBodySlot* s = mb_at(w, body);
        btMultiBody* mb = s->body.get();
        if (link == -1) {
            if (!mb->getBaseCollider()) throw not_found("multibody base has no collider");
            return mb->getBaseCollider();
        }
        if (link < 0 || link >= mb->getNumLinks()) throw not_found("no link " + std::to_string(link));
        if (!mb->getLink(link).m_collider) throw not_found("link " + std::to_string(link) + " has no collider");
        return mb->getLink(link).m_collider;
    }
    throw invalid_arg("unknown body kind " + std::to_string(kind));
}

}  // namespace bs

extern "C" int bs_body_create(bs_world* w, const bs_rigid_desc* d, int* out) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(d, "desc");
        BS_CHECK_PTR(out, "out");
        btCollisionShape* shape = bs::shape_at(w, d->shape);
        bool dynamic = d->kind == BS_BODY_DYNAMIC;
        if (d->kind != BS_BODY_DYNAMIC && d->kind != BS_BODY_STATIC && d->kind != BS_BODY_KINEMATIC)
            throw bs::invalid_arg("unknown body kind " + std::to_string(d->kind));
        if (dynamic && !(d->mass > 0.0 && std::isfinite(d->mass)))
            throw bs::invalid_arg("a dynamic body needs a positive finite mass");
        if (dynamic && shape->getShapeType() == STATIC_PLANE_PROXYTYPE)
            throw bs::invalid_arg("a static plane cannot be dynamic");
        btScalar mass = dynamic ? btScalar(d->mass) : btScalar(0);
        btVector3 inertia(0, 0, 0);
        if (dynamic) {
            if (d->inertia[0] < 0 || d->inertia[1] < 0 || d->inertia[2] < 0)
                shape->calculateLocalInertia(mass, inertia);
            else
                inertia = bs::vec(d->inertia);
        }
        btRigidBody::btRigidBodyConstructionInfo rbci(mass, nullptr, shape, inertia);
        rbci.m_startWorldTransform = bs::pose(d->pose);
        const btScalar sleep_threshold = btScalar(0.22360679775);
        rbci.m_angularSleepingThreshold = sleep_threshold;
        rbci.m_linearSleepingThreshold = sleep_threshold;
        rbci.m_linearDamping = btScalar(d->linear_damping);
        rbci.m_angularDamping = btScalar(d->angular_damping);
        auto body = std::make_unique<btRigidBody>(rbci);
        body->forceActivationState(DISABLE_DEACTIVATION);
        if (d->kind == BS_BODY_KINEMATIC)
            body->setCollisionFlags(body->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
        bs::apply_material(body.get(), &d->material);
        int index = int(w->bodies.size());
        body->setUserIndex(bs::KIND_RIGID);
        body->setUserIndex2(index);
        body->setUserIndex3(-1);
        if (d->group >= 0)
            w->world->addRigidBody(body.get(), d->group, d->mask);
        else
            w->world->addRigidBody(body.get());
        w->bodies.push_back(std::move(body));
        *out = index;
    })
}

extern "C" int bs_body_remove(bs_world* w, int body) {
    BS_GUARD({
        btRigidBody* b = bs::body_at(w, body);
        w->world->removeRigidBody(b);
        w->bodies[size_t(body)].reset();
    })
}

extern "C" int bs_body_pose(const bs_world* w, int body, double out[7]) {
    BS_GUARD({
        BS_CHECK_PTR(out, "out");
        bs::put_pose(bs::body_at(w, body)->getWorldTransform(), out);
    })
}

extern "C" int bs_body_set_pose(bs_world* w, int body, const double p[7]) {
    BS_GUARD({
        BS_CHECK_PTR(p, "pose");
        btRigidBody* b = bs::body_at(w, body);
        btTransform t = bs::pose(p);
        b->setWorldTransform(t);
        if (!b->isKinematicObject()) {
            // PyBullet resetBasePositionAndOrientation: pose, zero velocity,
            // AABB; the interpolation transform is left alone.
            b->setLinearVelocity(btVector3(0, 0, 0));
            b->setAngularVelocity(btVector3(0, 0, 0));
        }
        w->world->updateSingleAabb(b);
    })
}

extern "C" int bs_body_teleport(bs_world* w, int body, const double p[7]) {
    BS_GUARD({
        BS_CHECK_PTR(p, "pose");
        btRigidBody* b = bs::body_at(w, body);
        btTransform t = bs::pose(p);
        b->setWorldTransform(t);
        b->setInterpolationWorldTransform(t);
        b->setLinearVelocity(btVector3(0, 0, 0));
        b->setAngularVelocity(btVector3(0, 0, 0));
        b->setInterpolationLinearVelocity(btVector3(0, 0, 0));
        b->setInterpolationAngularVelocity(btVector3(0, 0, 0));
        w->world->updateSingleAabb(b);
    })
}

extern "C" int bs_body_velocity(const bs_world* w, int body, double out[6]) {
    BS_GUARD({
        BS_CHECK_PTR(out, "out");
        btRigidBody* b = bs::body_at(w, body);
        bs::put(b->getLinearVelocity(), out);
        bs::put(b->getAngularVelocity(), out + 3);
    })
}

extern "C" int bs_body_set_velocity(bs_world* w, int body, const double v[6]) {
    BS_GUARD({
        BS_CHECK_PTR(v, "velocity");
        btRigidBody* b = bs::body_at(w, body);
        b->setLinearVelocity(bs::vec(v));
        b->setAngularVelocity(bs::vec(v + 3));
    })
}

extern "C" int bs_body_set_material(bs_world* w, int body, const bs_material* m) {
    BS_GUARD({
        BS_CHECK_PTR(m, "material");
        bs::apply_material(bs::body_at(w, body), m);
    })
}

extern "C" int bs_body_mass_inertia(const bs_world* w, int body, double* mass, double inertia[3]) {
    BS_GUARD({
        BS_CHECK_PTR(mass, "mass");
        BS_CHECK_PTR(inertia, "inertia");
        btRigidBody* b = bs::body_at(w, body);
        *mass = b->getInvMass() > 0 ? 1.0 / double(b->getInvMass()) : 0.0;
        bs::put(b->getLocalInertia(), inertia);
    })
}

extern "C" int bs_body_apply_force(bs_world* w, int body, const double f[3], const double p[3]) {
    BS_GUARD({
        BS_CHECK_PTR(f, "force");
        BS_CHECK_PTR(p, "point");
        btRigidBody* b = bs::body_at(w, body);
        b->applyForce(bs::vec(f), bs::vec(p) - b->getCenterOfMassPosition());
    })
}
