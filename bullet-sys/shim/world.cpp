// world.cpp: error plumbing, world creation with PyBullet 3.2.7's settings,
// stepping and teardown. Values come from PhysicsServerCommandProcessor.cpp
// (createEmptyDynamicsWorld); see ARCHITECTURE.md for the list.
#include "internal.hpp"

#include <mutex>

namespace bs {

static thread_local std::string g_last_error;

void set_error(const std::string& msg) { g_last_error = msg; }
void clear_error() { g_last_error.clear(); }

}  // namespace bs

extern "C" const char* bs_last_error(void) { return bs::g_last_error.c_str(); }

extern "C" void bs_world_default_params(bs_world_params* out) {
    if (!out) return;
    out->gravity[0] = 0.0;
    out->gravity[1] = 0.0;
    out->gravity[2] = -9.81;
    out->fixed_dt_s = 1.0 / 240.0;
    out->num_solver_iterations = 50;
    out->erp = 0.2;
    out->contact_erp = 0.08;
    out->friction_erp = 0.2;
    out->linear_slop = 1e-5;
    out->warmstarting_factor = 0.1;
    out->residual_threshold = 1e-7;
    out->split_impulse = 1;
    out->split_impulse_penetration_threshold = -0.04;
    out->restitution_velocity_threshold = 0.2;
    out->contact_breaking_threshold = 0.02;
    out->filter_mode_or = 1;
}

// gDbvtMargin and gContactBreakingThreshold are process-wide globals of
// Bullet; PyBullet sets the first to 0 and leaves the second at 0.02.
static std::mutex g_globals_mutex;

extern "C" int bs_world_create(const bs_world_params* params, bs_world** out) {
    BS_GUARD({
        BS_CHECK_PTR(params, "params");
        BS_CHECK_PTR(out, "out");
        *out = nullptr;
        if (!(params->fixed_dt_s > 0.0)) throw bs::invalid_arg("fixed_dt_s must be > 0");
        if (params->num_solver_iterations < 1) throw bs::invalid_arg("num_solver_iterations must be >= 1");
        if (!(params->contact_breaking_threshold > 0.0))
            throw bs::invalid_arg("contact_breaking_threshold must be > 0");
        {
            std::lock_guard<std::mutex> lock(g_globals_mutex);
            gDbvtMargin = btScalar(0);
            gContactBreakingThreshold = btScalar(params->contact_breaking_threshold);
        }
        auto w = std::make_unique<bs_world>();
        w->params = *params;
        w->config = std::make_unique<btDefaultCollisionConfiguration>();
        w->dispatcher = std::make_unique<btCollisionDispatcher>(w->config.get());
        w->filter.use_or = params->filter_mode_or != 0;
        w->pair_cache = std::make_unique<btHashedOverlappingPairCache>();
        w->pair_cache->setOverlapFilterCallback(&w->filter);
        w->broadphase = std::make_unique<btDbvtBroadphase>(w->pair_cache.get());
        w->broadphase->setVelocityPrediction(0);
        w->solver = std::make_unique<btMultiBodyConstraintSolver>();
        w->world = std::make_unique<btMultiBodyDynamicsWorld>(w->dispatcher.get(), w->broadphase.get(),
                                                              w->solver.get(), w->config.get());
        w->world->setForceUpdateAllAabbs(false);
        w->world->setGravity(bs::vec(params->gravity));
        btContactSolverInfo& si = w->world->getSolverInfo();
        si.m_erp = btScalar(params->erp);
        si.m_erp2 = btScalar(params->contact_erp);
        si.m_frictionERP = btScalar(params->friction_erp);
        si.m_linearSlop = btScalar(params->linear_slop);
        si.m_numIterations = params->num_solver_iterations;
        si.m_minimumSolverBatchSize = 0;
        si.m_warmstartingFactor = btScalar(params->warmstarting_factor);
        si.m_leastSquaresResidualThreshold = btScalar(params->residual_threshold);
        si.m_splitImpulse = params->split_impulse;
        si.m_splitImpulsePenetrationThreshold = btScalar(params->split_impulse_penetration_threshold);
        si.m_restitutionVelocityThreshold = btScalar(params->restitution_velocity_threshold);
        *out = w.release();
    })
}

extern "C" void bs_world_destroy(bs_world* w) {
    if (!w) return;
    try {
        for (auto& slot : w->multibodies) {
            if (!slot) continue;
            if (slot->finalized) {
                for (auto& c : slot->constraints) w->world->removeMultiBodyConstraint(c.get());
                w->world->removeMultiBody(slot->body.get());
            }
            for (auto& c : slot->colliders) w->world->removeCollisionObject(c.get());
        }
        for (auto& b : w->bodies) {
            if (b) w->world->removeRigidBody(b.get());
        }
        w->multibodies.clear();
        w->bodies.clear();
        w->world.reset();
        w->solver.reset();
        w->broadphase.reset();
        w->pair_cache.reset();
        w->dispatcher.reset();
        w->config.reset();
        w->shapes.clear();  // compounds before their children does not matter: no child access
        delete w;
    } catch (...) {
        // Nothing sensible to report from a destructor; never unwind into C.
    }
}

extern "C" int bs_world_set_gravity(bs_world* w, const double gravity[3]) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(gravity, "gravity");
        w->world->setGravity(bs::vec(gravity));
        for (int i = 0; i < 3; i++) w->params.gravity[i] = gravity[i];
    })
}

extern "C" int bs_world_step(bs_world* w) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        // PyBullet (processForwardDynamicsCommand) adds joint damping torques
        // from the velocity at call time, then steps once with 0 substeps.
        for (auto& slot : w->multibodies) {
            if (!slot || !slot->finalized) continue;
            btMultiBody* mb = slot->body.get();
            for (int l = 0; l < mb->getNumLinks(); l++) {
                btMultibodyLink& link = mb->getLink(l);
                if (link.m_jointDamping == btScalar(0)) continue;
                int ndof = link.m_dofCount;
                for (int d = 0; d < ndof; d++) {
                    btScalar v = mb->getJointVelMultiDof(l)[d];
                    mb->addJointTorqueMultiDof(l, d, -link.m_jointDamping * v);
                }
            }
        }
        btScalar dt = btScalar(w->params.fixed_dt_s);
        w->world->stepSimulation(dt, 0, dt);
        w->steps += 1;
    })
}

extern "C" long long bs_world_step_count(const bs_world* w) { return w ? w->steps : 0; }
