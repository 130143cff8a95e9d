// multibody.cpp: Featherstone multibodies built link by link the way
// URDF2Bullet builds them, joint limits (max impulse 100), PyBullet's default
// joint motors (createJointMotors) and its POSITION/VELOCITY control semantics
// (processSendDesiredStateCommand), joint state and link poses.
#include "internal.hpp"

namespace bs {

MultiBodySlot* mb_at(const bs_world* w, int mb) {
    if (!w) throw invalid_arg("world is null");
    if (mb < 0 || size_t(mb) >= w->multibodies.size() || !w->multibodies[size_t(mb)])
        throw not_found("no multibody with index " + std::to_string(mb));
    return w->multibodies[size_t(mb)].get();
}

static MultiBodySlot* finalized_at(const bs_world* w, int mb) {
    MultiBodySlot* s = mb_at(w, mb);
    if (!s->finalized) throw invalid_arg("multibody " + std::to_string(mb) + " is not finalized");
    return s;
}

static bool supports_motor(const btMultiBody* mb, int link) {
    const btMultibodyLink& l = mb->getLink(link);
    return (l.m_jointType == btMultibodyLink::eRevolute || l.m_jointType == btMultibodyLink::ePrismatic) &&
           l.m_dofCount == 1;
}

// PhysicsServerCommandProcessor::processInitPoseCommand, after the joints:
// forward kinematics, collider transforms, then each collider's AABB.
void refresh_after_reset(bs_world* w, btMultiBody* body) {
    w->scratch_q.resize(body->getNumLinks() + 1);
    w->scratch_m.resize(body->getNumLinks() + 1);
    body->forwardKinematics(w->scratch_q, w->scratch_m);
    body->updateCollisionObjectWorldTransforms(w->scratch_q, w->scratch_m);
    if (body->getBaseCollider()) w->world->updateSingleAabb(body->getBaseCollider());
    for (int i = 0; i < body->getNumLinks(); i++)
        if (body->getLink(i).m_collider) w->world->updateSingleAabb(body->getLink(i).m_collider);
}

static btQuaternion quat(const double* q) {
    btQuaternion r = btQuaternion(btScalar(q[0]), btScalar(q[1]), btScalar(q[2]), btScalar(q[3]));
    if (r.length2() < btScalar(1e-12)) throw invalid_arg("quaternion has zero length");
    return r.normalized();
}

}  // namespace bs

extern "C" int bs_mb_create(bs_world* w, int num_links, double base_mass, const double base_inertia[3],
                            int fixed_base, int* out) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(base_inertia, "base_inertia");
        BS_CHECK_PTR(out, "out");
        if (num_links < 0 || num_links > 1024) throw bs::invalid_arg("num_links out of range");
        if (!(base_mass >= 0.0)) throw bs::invalid_arg("base mass must be >= 0");
        if (!fixed_base && !(base_mass > 0.0)) throw bs::invalid_arg("a floating base needs a positive mass");
        auto slot = std::make_unique<bs::MultiBodySlot>();
        slot->body = std::make_unique<btMultiBody>(num_links, btScalar(base_mass), bs::vec(base_inertia),
                                                   fixed_base != 0, false);
        slot->motors.assign(size_t(num_links), nullptr);
        slot->lower.assign(size_t(num_links), 0.0);
        slot->upper.assign(size_t(num_links), -1.0);
        int index = int(w->multibodies.size());
        slot->body->setUserIndex(index);
        w->multibodies.push_back(std::move(slot));
        *out = index;
    })
}

extern "C" int bs_mb_setup_link(bs_world* w, int mb, int link, const bs_link_desc* d) {
    BS_GUARD({
        BS_CHECK_PTR(d, "desc");
        bs::MultiBodySlot* s = bs::mb_at(w, mb);
        if (s->finalized) throw bs::invalid_arg("multibody is already finalized");
        btMultiBody* body = s->body.get();
        if (link < 0 || link >= body->getNumLinks()) throw bs::invalid_arg("link index out of range");
        if (d->parent < -1 || d->parent >= link)
            throw bs::invalid_arg("link " + std::to_string(link) + ": parent must come before the link");
        if (!(d->mass >= 0.0)) throw bs::invalid_arg("link mass must be >= 0");
        btQuaternion rot = bs::quat(d->rot_parent_to_this);
        btVector3 axis = bs::vec(d->axis);
        btVector3 a = bs::vec(d->parent_com_to_pivot);
        btVector3 b = bs::vec(d->pivot_to_com);
        btVector3 inertia = bs::vec(d->inertia);
        btScalar mass = btScalar(d->mass);
        bool dpc = d->disable_parent_collision != 0;
        switch (d->joint_type) {
            case BS_JOINT_REVOLUTE:
                body->setupRevolute(link, mass, inertia, d->parent, rot, axis, a, b, dpc);
                break;
            case BS_JOINT_PRISMATIC:
                body->setupPrismatic(link, mass, inertia, d->parent, rot, axis, a, b, dpc);
                break;
            case BS_JOINT_FIXED:
                body->setupFixed(link, mass, inertia, d->parent, rot, a, b);
                break;
            default:
                throw bs::invalid_arg("unknown joint type " + std::to_string(d->joint_type));
        }
        btMultibodyLink& l = body->getLink(link);
        l.m_jointDamping = btScalar(d->joint_damping);
        l.m_jointFriction = btScalar(d->joint_friction);
        l.m_jointLowerLimit = btScalar(d->lower);
        l.m_jointUpperLimit = btScalar(d->upper);
        l.m_jointMaxForce = btScalar(d->max_force);
        l.m_jointMaxVelocity = btScalar(d->max_velocity);
        s->lower[size_t(link)] = d->lower;
        s->upper[size_t(link)] = d->upper;
    })
}

extern "C" int bs_mb_add_collider(bs_world* w, int mb, int link, int shape, const bs_material* m, int group,
                                  int mask, const double initial_pose[7]) {
    BS_GUARD({
        bs::MultiBodySlot* s = bs::mb_at(w, mb);
        if (s->finalized) throw bs::invalid_arg("multibody is already finalized");
        btMultiBody* body = s->body.get();
        if (link < -1 || link >= body->getNumLinks()) throw bs::invalid_arg("link index out of range");
        btCollisionShape* sh = bs::shape_at(w, shape);
        if (link == -1 ? body->getBaseCollider() != nullptr : body->getLink(link).m_collider != nullptr)
            throw bs::invalid_arg("link " + std::to_string(link) + " already has a collider");
        auto col = std::make_unique<btMultiBodyLinkCollider>(body, link);
        col->setCollisionShape(sh);
        btTransform start;
        start.setIdentity();
        if (initial_pose) start = bs::pose(initial_pose);
        col->setWorldTransform(start);
        bool is_static_base = link < 0 && body->hasFixedBase();
        if (group < 0) {
            group = is_static_base ? int(btBroadphaseProxy::StaticFilter) : int(btBroadphaseProxy::DefaultFilter);
            mask = is_static_base ? int(btBroadphaseProxy::AllFilter ^ btBroadphaseProxy::StaticFilter)
                                  : int(btBroadphaseProxy::AllFilter);
        }
        col->setUserIndex(bs::KIND_MULTIBODY);
        col->setUserIndex2(mb);
        col->setUserIndex3(link);
        bs::apply_material(col.get(), m);
        w->world->addCollisionObject(col.get(), group, mask);
        if (link >= 0) {
            // URDF2Bullet: a link joined to a fixed base by fixed joints only is
            // static. Its loop stops before testing link 0; kept for parity.
            if (body->getBaseMass() == 0) {
                bool all_fixed = true;
                int test = link;
                do {
                    if (body->getLink(test).m_jointType != btMultibodyLink::eFixed) {
                        all_fixed = false;
                        break;
                    }
                    test = body->getLink(test).m_parent;
                } while (test > 0);
                if (all_fixed) col->setCollisionFlags(col->getCollisionFlags() | btCollisionObject::CF_STATIC_OBJECT);
            }
            body->getLink(link).m_collider = col.get();
        } else {
            if (body->getBaseMass() == 0)
                col->setCollisionFlags(col->getCollisionFlags() | btCollisionObject::CF_STATIC_OBJECT);
            body->setBaseCollider(col.get());
        }
        s->colliders.push_back(std::move(col));
    })
}

extern "C" int bs_mb_finalize(bs_world* w, int mb, int self_collision, const double base_pose[7]) {
    BS_GUARD({
        BS_CHECK_PTR(base_pose, "base_pose");
        bs::MultiBodySlot* s = bs::mb_at(w, mb);
        if (s->finalized) throw bs::invalid_arg("multibody is already finalized");
        btMultiBody* body = s->body.get();
        body->setHasSelfCollision(self_collision != 0);
        body->finalizeMultiDof();
        body->setBaseWorldTransform(bs::pose(base_pose));
        w->scratch_q.resize(body->getNumLinks() + 1);
        w->scratch_m.resize(body->getNumLinks() + 1);
        body->forwardKinematics(w->scratch_q, w->scratch_m);
        body->updateCollisionObjectWorldTransforms(w->scratch_q, w->scratch_m);
        // Limits in link order (URDF2Bullet adds them while building links).
        for (int l = 0; l < body->getNumLinks(); l++) {
            const btMultibodyLink& link = body->getLink(l);
            bool limited_type = link.m_jointType == btMultibodyLink::eRevolute ||
                                link.m_jointType == btMultibodyLink::ePrismatic;
            if (limited_type && s->lower[size_t(l)] <= s->upper[size_t(l)]) {
                auto con = std::make_unique<btMultiBodyJointLimitConstraint>(
                    body, l, btScalar(s->lower[size_t(l)]), btScalar(s->upper[size_t(l)]));
                w->world->addMultiBodyConstraint(con.get());
                s->constraints.push_back(std::move(con));
            }
        }
        w->world->addMultiBody(body);
        // PhysicsServerCommandProcessor::createJointMotors.
        for (int l = 0; l < body->getNumLinks(); l++) {
            if (!bs::supports_motor(body, l)) continue;
            auto motor = std::make_unique<btMultiBodyJointMotor>(body, l, 0, btScalar(0), btScalar(1.0));
            motor->setPositionTarget(0, 0);
            motor->setVelocityTarget(0, 1);
            w->world->addMultiBodyConstraint(motor.get());
            motor->finalizeMultiDof();
            s->motors[size_t(l)] = motor.get();
            s->constraints.push_back(std::move(motor));
        }
        s->finalized = true;
    })
}

extern "C" int bs_mb_remove(bs_world* w, int mb) {
    BS_GUARD({
        bs::MultiBodySlot* s = bs::mb_at(w, mb);
        if (s->finalized) {
            for (auto& c : s->constraints) w->world->removeMultiBodyConstraint(c.get());
            w->world->removeMultiBody(s->body.get());
        }
        for (auto& c : s->colliders) w->world->removeCollisionObject(c.get());
        w->multibodies[size_t(mb)].reset();
    })
}

extern "C" int bs_mb_num_links(const bs_world* w, int mb, int* out) {
    BS_GUARD({
        BS_CHECK_PTR(out, "out");
        *out = bs::mb_at(w, mb)->body->getNumLinks();
    })
}

extern "C" int bs_mb_joint_positions(const bs_world* w, int mb, double* out, int n) {
    BS_GUARD({
        BS_CHECK_PTR(out, "out");
        btMultiBody* body = bs::mb_at(w, mb)->body.get();
        if (n != body->getNumLinks()) throw bs::invalid_arg("expected one value per link");
        for (int l = 0; l < n; l++) out[l] = body->getLink(l).m_dofCount == 1 ? double(body->getJointPos(l)) : 0.0;
    })
}

extern "C" int bs_mb_joint_velocities(const bs_world* w, int mb, double* out, int n) {
    BS_GUARD({
        BS_CHECK_PTR(out, "out");
        btMultiBody* body = bs::mb_at(w, mb)->body.get();
        if (n != body->getNumLinks()) throw bs::invalid_arg("expected one value per link");
        for (int l = 0; l < n; l++) out[l] = body->getLink(l).m_dofCount == 1 ? double(body->getJointVel(l)) : 0.0;
    })
}

extern "C" int bs_mb_reset_joints(bs_world* w, int mb, const double* q, const double* qd, int n) {
    BS_GUARD({
        BS_CHECK_PTR(q, "q");
        btMultiBody* body = bs::mb_at(w, mb)->body.get();
        if (n != body->getNumLinks()) throw bs::invalid_arg("expected one value per link");
        for (int l = 0; l < n; l++) {
            if (body->getLink(l).m_dofCount != 1) continue;
            if (!std::isfinite(q[l]) || (qd && !std::isfinite(qd[l])))
                throw bs::invalid_arg("joint state of link " + std::to_string(l) + " is not finite");
            btScalar pos = btScalar(q[l]);
            btScalar zero = btScalar(0);
            btScalar vel = qd ? btScalar(qd[l]) : zero;
            body->setJointPosMultiDof(l, &pos);
            body->setJointVelMultiDof(l, &zero);
            body->setJointVelMultiDof(l, &vel);
        }
        bs::refresh_after_reset(w, body);
    })
}

extern "C" int bs_mb_reset_joint(bs_world* w, int mb, int link, double q, double qd) {
    BS_GUARD({
        btMultiBody* body = bs::mb_at(w, mb)->body.get();
        if (link < 0 || link >= body->getNumLinks() || body->getLink(link).m_dofCount != 1)
            throw bs::not_found("link " + std::to_string(link) + " has no one-dof joint");
        if (!std::isfinite(q) || !std::isfinite(qd)) throw bs::invalid_arg("joint state is not finite");
        body->setJointPos(link, btScalar(q));
        body->setJointVel(link, btScalar(0));
        body->setJointVel(link, btScalar(qd));
        bs::refresh_after_reset(w, body);
    })
}

extern "C" int bs_mb_link_com_poses(const bs_world* w, int mb, double* out, int n) {
    BS_GUARD({
        BS_CHECK_PTR(out, "out");
        btMultiBody* body = bs::mb_at(w, mb)->body.get();
        if (n != body->getNumLinks() + 1) throw bs::invalid_arg("expected num_links + 1 poses");
        bs::put_pose(body->getBaseWorldTransform(), out);
        for (int l = 0; l < body->getNumLinks(); l++) bs::put_pose(body->getLink(l).m_cachedWorldTransform, out + 7 * (l + 1));
    })
}

extern "C" int bs_mb_forward_kinematics(bs_world* w, int mb) {
    BS_GUARD({
        btMultiBody* body = bs::mb_at(w, mb)->body.get();
        w->scratch_q.resize(body->getNumLinks() + 1);
        w->scratch_m.resize(body->getNumLinks() + 1);
        body->forwardKinematics(w->scratch_q, w->scratch_m);
    })
}

extern "C" int bs_mb_motor_control(bs_world* w, int mb, int mode, const int* links, int n, const double* tq,
                                   const double* tqd, const double* kp, const double* kd, const double* force) {
    BS_GUARD({
        BS_CHECK_PTR(links, "links");
        BS_CHECK_PTR(force, "max_force");
        bs::MultiBodySlot* s = bs::finalized_at(w, mb);
        btMultiBody* body = s->body.get();
        if (mode != BS_CONTROL_POSITION && mode != BS_CONTROL_VELOCITY)
            throw bs::invalid_arg("unknown control mode " + std::to_string(mode));
        if (mode == BS_CONTROL_POSITION) BS_CHECK_PTR(tq, "target_q");
        if (mode == BS_CONTROL_VELOCITY) BS_CHECK_PTR(tqd, "target_qd");
        const btScalar dt = btScalar(w->params.fixed_dt_s);
        // Validate everything before changing any motor.
        for (int i = 0; i < n; i++) {
            int l = links[i];
            if (l < 0 || l >= body->getNumLinks() || !s->motors[size_t(l)])
                throw bs::not_found("link " + std::to_string(l) + " has no joint motor");
            if (!(force[i] >= 0.0)) throw bs::invalid_arg("max force must be >= 0");
            if (mode == BS_CONTROL_POSITION && !std::isfinite(tq[i]))
                throw bs::invalid_arg("target position is not finite");
        }
        for (int i = 0; i < n; i++) {
            int l = links[i];
            btMultiBodyJointMotor* motor = s->motors[size_t(l)];
            double v = tqd ? tqd[i] : 0.0;
            if (mode == BS_CONTROL_POSITION) {
                double q = tq[i];
                const btMultibodyLink& link = body->getLink(l);
                if (link.m_jointLowerLimit <= link.m_jointUpperLimit) {
                    btScalar qc = btScalar(q);
                    btClamp(qc, link.m_jointLowerLimit, link.m_jointUpperLimit);
                    q = double(qc);
                }
                motor->setVelocityTarget(btScalar(v), btScalar(kd ? kd[i] : 1.0));
                motor->setPositionTarget(btScalar(q), btScalar(kp ? kp[i] : 0.1));
            } else {
                motor->setVelocityTarget(btScalar(v), btScalar(kd ? kd[i] : 1.0));
                motor->setPositionTarget(0, 0);
                motor->setRhsClamp(SIMD_INFINITY);
            }
            motor->setMaxAppliedImpulse(btScalar(force[i]) * dt);
        }
    })
}

extern "C" int bs_mb_motor_forces(const bs_world* w, int mb, double* out, int n) {
    BS_GUARD({
        BS_CHECK_PTR(out, "out");
        bs::MultiBodySlot* s = bs::finalized_at(w, mb);
        if (n != s->body->getNumLinks()) throw bs::invalid_arg("expected one value per link");
        for (int l = 0; l < n; l++) {
            btMultiBodyJointMotor* m = s->motors[size_t(l)];
            out[l] = m ? double(m->getAppliedImpulse(0)) / w->params.fixed_dt_s : 0.0;
        }
    })
}
