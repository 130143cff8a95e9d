// queries.cpp: contact points of the last step (PyBullet getContactPoints),
// closest points between two objects (getClosestPoints) and ray tests.
#include "internal.hpp"

namespace bs {

static void fill_point(const btManifoldPoint& pt, bool swap, double dt, bs_contact* c) {
    if (swap) {
        put(pt.getPositionWorldOnB(), c->position_on_a);
        put(pt.getPositionWorldOnA(), c->position_on_b);
        put(-pt.m_normalWorldOnB, c->normal_on_b);
    } else {
        put(pt.getPositionWorldOnA(), c->position_on_a);
        put(pt.getPositionWorldOnB(), c->position_on_b);
        put(pt.m_normalWorldOnB, c->normal_on_b);
    }
    c->distance = double(pt.getDistance());
    c->normal_force = double(pt.getAppliedImpulse()) / dt;
    c->lateral_friction1 = double(pt.m_appliedImpulseLateral1) / dt;
    c->lateral_friction2 = double(pt.m_appliedImpulseLateral2) / dt;
    put(pt.m_lateralFrictionDir1, c->lateral_dir1);
    put(pt.m_lateralFrictionDir2, c->lateral_dir2);
}

struct ClosestCallback : public btCollisionWorld::ContactResultCallback {
    const btCollisionObject* a;
    double dt;
    std::vector<bs_contact> points;
    btScalar addSingleResult(btManifoldPoint& cp, const btCollisionObjectWrapper* w0, int, int,
                             const btCollisionObjectWrapper* w1, int, int) override {
        bs_contact c{};
        bool swap = w0->getCollisionObject() != a;
        const btCollisionObject* oa = swap ? w1->getCollisionObject() : w0->getCollisionObject();
        const btCollisionObject* ob = swap ? w0->getCollisionObject() : w1->getCollisionObject();
        identify(oa, &c.kind_a, &c.body_a, &c.link_a);
        identify(ob, &c.kind_b, &c.body_b, &c.link_b);
        fill_point(cp, swap, dt, &c);
        c.normal_force = 0.0;
        c.lateral_friction1 = 0.0;
        c.lateral_friction2 = 0.0;
        points.push_back(c);
        return 1;
    }
};

}  // namespace bs

extern "C" int bs_contacts(const bs_world* w, bs_contact* out, int cap, int* out_n) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(out_n, "out_n");
        if (cap > 0) BS_CHECK_PTR(out, "out");
        const btDispatcher* d = w->dispatcher.get();
        int total = 0;
        for (int m = 0; m < d->getNumManifolds(); m++) {
            const btPersistentManifold* man = const_cast<btDispatcher*>(d)->getManifoldByIndexInternal(m);
            int a_kind, a_body, a_link, b_kind, b_body, b_link;
            bs::identify(man->getBody0(), &a_kind, &a_body, &a_link);
            bs::identify(man->getBody1(), &b_kind, &b_body, &b_link);
            for (int p = 0; p < man->getNumContacts(); p++) {
                if (total < cap) {
                    bs_contact* c = out + total;
                    c->kind_a = a_kind;
                    c->body_a = a_body;
                    c->link_a = a_link;
                    c->kind_b = b_kind;
                    c->body_b = b_body;
                    c->link_b = b_link;
                    bs::fill_point(man->getContactPoint(p), false, w->params.fixed_dt_s, c);
                }
                total++;
            }
        }
        *out_n = total;
    })
}

extern "C" int bs_closest_points(bs_world* w, int kind_a, int body_a, int link_a, int kind_b, int body_b,
                                 int link_b, double max_distance, bs_contact* out, int cap, int* out_n) {
    BS_GUARD({
        BS_CHECK_PTR(out_n, "out_n");
        if (cap > 0) BS_CHECK_PTR(out, "out");
        if (!(max_distance >= 0.0)) throw bs::invalid_arg("max_distance must be >= 0");
        btCollisionObject* a = bs::object_at(w, kind_a, body_a, link_a);
        btCollisionObject* b = bs::object_at(w, kind_b, body_b, link_b);
        bs::ClosestCallback cb;
        cb.a = a;
        cb.dt = w->params.fixed_dt_s;
        cb.m_closestDistanceThreshold = btScalar(max_distance);
        w->world->contactPairTest(a, b, cb);
        int n = int(cb.points.size());
        for (int i = 0; i < n && i < cap; i++) out[i] = cb.points[size_t(i)];
        *out_n = n;
    })
}

extern "C" int bs_ray_test(const bs_world* w, const double from[3], const double to[3], bs_ray_hit* out) {
    BS_GUARD({
        BS_CHECK_PTR(w, "world");
        BS_CHECK_PTR(from, "from");
        BS_CHECK_PTR(to, "to");
        BS_CHECK_PTR(out, "out");
        btVector3 f = bs::vec(from), t = bs::vec(to);
        btCollisionWorld::ClosestRayResultCallback cb(f, t);
        w->world->rayTest(f, t, cb);
        *out = bs_ray_hit{};
        out->hit = cb.hasHit() ? 1 : 0;
        out->kind = out->body = out->link = -1;
        if (cb.hasHit()) {
            bs::identify(cb.m_collisionObject, &out->kind, &out->body, &out->link);
            out->fraction = double(cb.m_closestHitFraction);
            bs::put(cb.m_hitPointWorld, out->position);
            bs::put(cb.m_hitNormalWorld, out->normal);
        }
    })
}
