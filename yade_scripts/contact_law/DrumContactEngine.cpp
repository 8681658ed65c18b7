// drum-segregation fused contact engine; what it computes and in which order: DrumContactEngine.hpp.
#include "DrumContactEngine.hpp"
#include <core/Cell.hpp>
#include <core/EnergyTracker.hpp>
#include <core/Scene.hpp>
#include <core/State.hpp>
#include <pkg/common/Sphere.hpp>
#include <algorithm>
#include <chrono>
#include <limits>
#include <cmath>
#include <stdexcept>
#include <string>
#ifdef YADE_OPENMP
#include <omp.h>
#endif

namespace yade {

YADE_PLUGIN((DrumContactEngine));

namespace {
	// layout of the per-thread accumulator: energies, then counts
	enum { kCounts = schaefer::nEnergies, kOnWalls = kCounts + 7 };
	static_assert(kOnWalls + 4 <= 32, "per-thread accumulator too small");

	int threadCount()
	{
#ifdef YADE_OPENMP
		return omp_get_max_threads();
#else
		return 1;
#endif
	}
	double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
	int    threadId()
	{
#ifdef YADE_OPENMP
		return omp_get_thread_num();
#else
		return 0;
#endif
	}
	// closest point of the triangle (a, b, c) to p, all in one plane: the vertex, edge or
	// face region p lies in (tests on the dot products with the edges from each vertex)
	Vector2r closestOnTriangle(const Vector2r& p, const Vector2r& a, const Vector2r& b, const Vector2r& c)
	{
		const Vector2r ab = b - a, ac = c - a;
		const Real     d1 = ab.dot(p - a), d2 = ac.dot(p - a);
		if (d1 <= 0 && d2 <= 0) return a;
		const Real d3 = ab.dot(p - b), d4 = ac.dot(p - b);
		if (d3 >= 0 && d4 <= d3) return b;
		const Real d5 = ab.dot(p - c), d6 = ac.dot(p - c);
		if (d6 >= 0 && d5 <= d6) return c;
		if (d1 * d4 - d3 * d2 <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;                  // edge ab
		if (d5 * d2 - d1 * d6 <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;                  // edge ac
		if (d3 * d6 - d5 * d4 <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b); // edge bc
		return p; // inside
	}
}

py::list DrumContactEngine::energyNamesPy() const
{
	py::list ret;
	for (const auto& n : schaefer::energyNames())
		ret.append(n);
	return ret;
}

void DrumContactEngine::scanBodies()
{
	ids.clear();
	states.clear();
	rad.clear();
	mass.clear();
	inertia.clear();
	large.clear();
	for (const auto& b : *scene->bodies) {
		if (!b) continue;
		const Sphere* s = dynamic_cast<const Sphere*>(b->shape.get());
		if (!s) continue;
		ids.push_back(b->id);
		states.push_back(b->state);
		rad.push_back(s->radius);
		mass.push_back(b->state->mass);
		inertia.push_back(b->state->inertia);
		large.push_back((b->groupMask & largeMask) != 0 ? 1 : 0);
	}
	bodiesSeen = scene->bodies->size();
	nSpheres   = (int)ids.size();
	// the internal order: `order` when it is a permutation of these spheres (a resumed run),
	// else body order
	if (order.size() == ids.size() && !ids.empty()) {
		std::vector<int> where(scene->bodies->size(), -1);
		for (size_t k = 0; k < ids.size(); k++)
			where[ids[k]] = (int)k;
		std::vector<int> perm;
		perm.reserve(ids.size());
		for (Body::id_t id : order) {
			if (id < 0 || id >= (Body::id_t)where.size() || where[id] < 0) break;
			perm.push_back(where[id]);
			where[id] = -1; // each once
		}
		if (perm.size() == ids.size()) permute(perm);
	}
	order.assign(ids.begin(), ids.end());
	rMax       = 0;
	for (Real r : rad)
		rMax = std::max(rMax, r);
	// eta_n by class when every sphere of a species has the same mass (the drum's case);
	// otherwise per contact from the pair's masses
	uniformMass          = true;
	bool seen[2]         = { false, false };
	for (size_t i = 0; i < ids.size(); i++) {
		const int s = large[i];
		if (!seen[s]) {
			seen[s]          = true;
			massBySpecies[s] = mass[i];
		} else if (mass[i] != massBySpecies[s]) {
			uniformMass = false;
		}
	}
	for (int a = 0; a < 2; a++) {
		for (int b = a; b < 2; b++) {
			const Real m1 = massBySpecies[a], m2 = massBySpecies[b];
			etaNPair[a + b] = (m1 > 0 && m2 > 0) ? schaefer::normalDamping(kn, restitution, m1 * m2 / (m1 + m2)) : 0;
		}
		etaNWall[a] = massBySpecies[a] > 0 ? schaefer::normalDamping(kn, restitution, massBySpecies[a]) : 0;
	}
	const size_t n = ids.size();
	sph.assign(n, SphereState());
	for (size_t i = 0; i < n; i++)
		sph[i].r = rad[i];
	refPos.assign(n, Vector3r::Zero());
	listStale = true;
	rescan    = false;
	haveState = false; // gathered from the bodies at the next step
}

void DrumContactEngine::permute(const std::vector<int>& perm)
{
	auto apply = [&](auto& v) {
		auto old = v;
		for (size_t k = 0; k < perm.size(); k++)
			v[k] = old[perm[k]];
	};
	apply(ids);
	apply(states);
	apply(rad);
	apply(mass);
	apply(inertia);
	apply(large);
	if (sph.size() == perm.size()) apply(sph); // (scanBodies sets sph up after permuting)
}

void DrumContactEngine::sortAlongAxis()
{
	const int  n        = (int)ids.size();
	const bool periodic = scene->isPeriodic;
	const Real period   = periodic ? scene->cell->hSize(1, 1) : 0;
	std::vector<std::pair<Real, Body::id_t>> key(n);
	for (int i = 0; i < n; i++) {
		Real y = ownsState() ? sph[i].x[1] : states[i]->pos[1];
		if (periodic) y -= period * std::floor(y / period);
		key[i] = { std::isfinite(y) ? y : std::numeric_limits<Real>::infinity(), ids[i] };
	}
	std::vector<int> perm(n);
	for (int i = 0; i < n; i++)
		perm[i] = i;
	std::sort(perm.begin(), perm.end(), [&](int a, int b) { return key[a] < key[b]; }); // ties: by body id
	permute(perm);
	order.assign(ids.begin(), ids.end());
	for (int i = 0; i < n; i++)
		sph[i].r = rad[i]; // permuted with the rest (gathered again at this step unless the engine owns it); the list is rebuilt (listStale)
	sorts++;
	listStale = true;
}

void DrumContactEngine::putState(size_t i)
{
	State& s = *states[i];
	s.pos    = sph[i].x;
	s.vel    = sph[i].v;
	s.angVel = sph[i].w;
}

void DrumContactEngine::syncBodies()
{
	if (!ownsState()) return;
	for (size_t i = 0; i < states.size(); i++)
		putState(i);
}

void DrumContactEngine::rebuild()
{
	const int  n        = (int)ids.size();
	const bool periodic = scene->isPeriodic;
	const Real period   = periodic ? scene->cell->hSize(1, 1) : 0;
	const Real cs       = 2 * rMax + skin;
	// bounding box of the finite positions
	Vector3r lo = Vector3r::Constant(std::numeric_limits<Real>::infinity()), hi = -lo;
	nonFinite   = 0;
	for (int i = 0; i < n; i++) {
		if (!sph[i].x.allFinite()) {
			nonFinite++;
			continue;
		}
		lo = lo.cwiseMin(sph[i].x);
		hi = hi.cwiseMax(sph[i].x);
	}
	int nc[3] = { 1, 1, 1 };
	for (int a = 0; a < 3; a++) {
		if (hi[a] >= lo[a]) nc[a] = std::max(1, std::min(1024, (int)std::floor((hi[a] - lo[a]) / cs) + 1));
	}
	Real cellLenY = cs;
	if (periodic) { // bins tile the period exactly; fewer than 3 would visit a bin twice
		nc[1]    = (int)std::floor(period / cs);
		if (nc[1] < 3) nc[1] = 1;
		cellLenY = period / nc[1];
		lo[1]    = 0;
	}
	auto binOf = [&](const Vector3r& p) -> int {
		int ix = std::min(nc[0] - 1, std::max(0, (int)std::floor((p[0] - lo[0]) / cs)));
		int iz = std::min(nc[2] - 1, std::max(0, (int)std::floor((p[2] - lo[2]) / cs)));
		int iy;
		if (periodic) {
			Real y = p[1] - period * std::floor(p[1] / period);
			iy     = std::min(nc[1] - 1, std::max(0, (int)std::floor(y / cellLenY)));
		} else {
			iy = std::min(nc[1] - 1, std::max(0, (int)std::floor((p[1] - lo[1]) / cs)));
		}
		return (ix * nc[1] + iy) * nc[2] + iz;
	};
	const int nCells = nc[0] * nc[1] * nc[2];
	cellStart.assign(nCells + 1, 0);
	cellOf.assign(n, -1);
	for (int i = 0; i < n; i++) {
		if (!sph[i].x.allFinite()) continue;
		cellOf[i] = binOf(sph[i].x);
		cellStart[cellOf[i] + 1]++;
	}
	for (int c = 0; c < nCells; c++)
		cellStart[c + 1] += cellStart[c];
	cellNext.assign(std::max(1, cellStart[nCells]), 0); // spheres sorted by cell, in index order within a cell
	{
		std::vector<int> fill(cellStart.begin(), cellStart.end() - 1);
		for (int i = 0; i < n; i++)
			if (cellOf[i] >= 0) cellNext[fill[cellOf[i]]++] = i;
	}
	nbrStart.assign(n + 1, 0);
	nbr.clear();
	const int dyLo = nc[1] == 1 ? 0 : -1, dyHi = nc[1] == 1 ? 0 : 1;
	for (int i = 0; i < n; i++) {
		nbrStart[i] = (int)nbr.size();
		if (cellOf[i] < 0) continue;
		const int c  = cellOf[i];
		const int ix = c / (nc[1] * nc[2]), iy = (c / nc[2]) % nc[1], iz = c % nc[2];
		for (int dx = -1; dx <= 1; dx++) {
			const int jx = ix + dx;
			if (jx < 0 || jx >= nc[0]) continue;
			for (int dy = dyLo; dy <= dyHi; dy++) {
				int jy = iy + dy;
				if (periodic) jy = (jy + nc[1]) % nc[1];
				else if (jy < 0 || jy >= nc[1]) continue;
				for (int dz = -1; dz <= 1; dz++) {
					const int jz = iz + dz;
					if (jz < 0 || jz >= nc[2]) continue;
					const int cell = (jx * nc[1] + jy) * nc[2] + jz;
					for (int e = cellStart[cell]; e < cellStart[cell + 1]; e++) {
						const int j = cellNext[e];
						// each pair is listed once, under its owner: the lower index when i + j is
						// even, the higher when odd, so every sphere owns about half its
						// neighbours and a static split of the spheres balances the threads
						if (j == i || ((i + j) % 2 == 0) != (i < j)) continue;
						Vector3r d = sph[j].x - sph[i].x;
						if (periodic) d[1] -= period * std::round(d[1] / period);
						const Real cut = rad[i] + rad[j] + skin;
						if (d.squaredNorm() < cut * cut) nbr.push_back(j);
					}
				}
			}
		}
		std::sort(nbr.begin() + nbrStart[i], nbr.end());
	}
	nbrStart[n] = (int)nbr.size();
	listEntries = (int)nbr.size();
	// spheres that may reach the shell or an end wall before the next rebuild
	nearShell.clear();
	nearEnd.clear();
	const Real inradius = inradiusOfShell();
	for (int i = 0; i < n; i++) {
		if (!sph[i].x.allFinite()) continue;
		const Vector3r& p = sph[i].x;
		if (sides > 0 && std::hypot(p[0], p[2]) > inradius - rad[i] - skin) nearShell.push_back(i);
		if (endWalls && std::abs(p[1]) > halfLength - rad[i] - skin) nearEnd.push_back(i);
	}
	shellSector.assign(nearShell.size(), -1);
	for (int i = 0; i < n; i++)
		refPos[i] = sph[i].x;
	rebuilds++;
	listStale = false;
}

// 3. sphere pairs of the spheres iLo..iHi-1 (body 1 = i, the pair's owner; body 2 = j), into a
// thread's force buffer and accumulator. Thread t owns a contiguous range of spheres: with the
// spheres ordered along the axis, a slab of the drum (equal counts; a fixed function of the order
// and the thread count: deterministic). The geometry is Ig2_Sphere_Sphere_ScGeom's written with
// scalar lever arms: c = x_1 + a_1 n, a_1 = r_1 - overlap/2, a_2 = dist - a_1, so c - x_1 = a_1 n,
// c - x_2 = -a_2 n and u = v_2 - v_1 - (a_1 w_1 + a_2 w_2) x n; torques (c - x_k) x (-+F) only see
// F_t: T_1 = -a_1 n x F_t, T_2 = -a_2 n x F_t. Its own function (not inlined), so that its machine
// code does not change with the code around it.
__attribute__((noinline)) void DrumContactEngine::pairForces(
        int iLo, int iHi, bool periodic, Real period, std::vector<ForceTorque>& FTv, std::array<Real, 32>& E) const
{
	// the law's constants as locals: the force buffer's stores could otherwise alias them, and
	// they would be read again from the engine after each one
	const Real kn = this->kn, etaT = this->etaT, mu = this->mu, restitution = this->restitution;
	const Real etaNPair[3] = { this->etaNPair[0], this->etaNPair[1], this->etaNPair[2] };
	const bool uniformMass = this->uniformMass;
	const SphereState* const sph   = this->sph.data();
	const Real* const        rad   = this->rad.data();
	const Real* const        mass  = this->mass.data();
	const char* const        large = this->large.data();
	const int* const         nbr   = this->nbr.data();
	const int* const         nbrStart = this->nbrStart.data();
	ForceTorque* const       FT    = FTv.data();
	Real eN[3] = { 0, 0, 0 }, eT[3] = { 0, 0, 0 }, eEl = 0;
	int  cnt[3] = { 0, 0, 0 };
	for (int i = iLo; i < iHi; i++) {
		const Vector3r x1 = sph[i].x;
		const Vector3r v1 = sph[i].v;
		const Vector3r w1 = sph[i].w;
		const Real     r1 = rad[i];
		Vector3r       Fi = Vector3r::Zero(), Ti = Vector3r::Zero();
		for (int e = nbrStart[i]; e < nbrStart[i + 1]; e++) {
			const int j = nbr[e];
			Vector3r  d = sph[j].x - x1;
			if (periodic) d[1] -= period * std::round(d[1] / period);
			const Real sumR = r1 + sph[j].r;
			const Real d2   = d.squaredNorm();
			if (!(d2 < sumR * sumR)) continue;
			const Real     dist    = std::sqrt(d2);
			const Vector3r normal  = d * (1 / dist);
			const Real     overlap = sumR - dist;
			const Real     a1      = r1 - 0.5 * overlap;
			const Real     a2      = dist - a1;
			const Vector3r u       = sph[j].v - v1 - (a1 * w1 + a2 * sph[j].w).cross(normal);
			const int      cls     = large[i] + large[j];
			const Real     etaN    = uniformMass ? etaNPair[cls]
			                                     : schaefer::normalDamping(kn, restitution, mass[i] * mass[j] / (mass[i] + mass[j]));
			const auto     c       = schaefer::contactForce(kn, etaN, etaT, mu, overlap, normal, u);
			const Vector3r nxFt    = normal.cross(c.F_t);
			Fi -= c.F;
			FT[j].f += c.F;
			Ti -= a1 * nxFt;
			FT[j].t -= a2 * nxFt;
			eN[cls] += etaN * c.u_n * c.u_n;
			eT[cls] += c.p_t;
			eEl += overlap * overlap;
			cnt[cls]++;
		}
		FT[i].f += Fi;
		FT[i].t += Ti;
	}
	for (int k = 0; k < 3; k++) {
		E[2 * k] += eN[k];
		E[2 * k + 1] += eT[k];
		E[kCounts + k] += cnt[k];
	}
	E[schaefer::idElastic] += 0.5 * kn * eEl;
}

void DrumContactEngine::action()
{
	if (rescan || scene->bodies->size() != bodiesSeen) scanBodies();
	const int n = (int)ids.size();
	if (n == 0) {
		if (omega != 0) rotationSteps++;
		turnBodies();
		return;
	}
	const int nt = threadCount();
	if (nt != nThreads) {
		nThreads = nt;
		ftBuf.assign(nt, {});
		eBuf.assign(nt, {});
	}
	const bool periodic = scene->isPeriodic;
	const Real period   = periodic ? scene->cell->hSize(1, 1) : 0;
	if (facetTriangles && (periodic || axialRings < 1))
		throw std::invalid_argument("DrumContactEngine: facetTriangles needs a walled drum (not periodic) and axialRings >= 1 (axialRings = "
		                            + std::to_string(axialRings) + ")");
	// 0. every sortEvery steps, spheres ordered along the axis: each thread's contiguous range
	// is then a slab of the drum, whose partners are mostly its own (in its own cache)
	if (sortEvery > 0 && (stepsSinceSort < 0 || stepsSinceSort >= sortEvery)) {
		sortAlongAxis();
		stepsSinceSort = 0;
	}
	stepsSinceSort++;
	// 1. gather the spheres' state (unless the engine owns it: integrate, after the first step);
	// largest displacement since the last build
	double clock = now();
	auto   lap   = [&](int section) {
                const double t1 = now();
                sectionTimes[section] += t1 - clock;
                clock = t1;
	};
	Real maxDisp2 = 0;
	int  bad      = 0;
	const bool gather   = !ownsState();
#pragma omp parallel for schedule(static) reduction(max : maxDisp2) reduction(+ : bad)
	for (int i = 0; i < n; i++) {
		if (gather) {
			const State& s = *states[i];
			sph[i].x       = s.pos;
			sph[i].v       = s.vel;
			sph[i].w       = s.angVel;
		}
		if (!sph[i].x.allFinite()) {
			bad++;
			continue;
		}
		maxDisp2 = std::max(maxDisp2, (sph[i].x - refPos[i]).squaredNorm());
	}
	haveState = true;
	lap(0);
	// 2. rebuild when a sphere may have met a partner outside the list
	if (rebuilds == 0 || listStale || !(maxDisp2 <= 0.25 * skin * skin) || bad != nonFinite) rebuild();
	nonFinite = bad;
	lap(1);

	// shell vertices at this step
	const int             m     = sides;
	const Real            angle = phase - omega * scene->dt * (Real)rotationSteps;
	const Real            beta  = m > 0 ? 2 * M_PI / m : 0;
	std::vector<Vector2r> vert(m + 1), tang(m);
	for (int k = 0; k <= m; k++)
		vert[k] = Vector2r(drumRadius * std::cos(angle + k * beta), drumRadius * std::sin(angle + k * beta));
	const Real side = m > 0 ? (vert[1] - vert[0]).norm() : 0;
	for (int k = 0; k < m; k++)
		tang[k] = (vert[k + 1] - vert[k]) / side;
	// strips on each side of a sphere's sector worth testing: strip k0 + j lies at least
	// inradius sin((j - 1) beta) from any point of sector k0
	const Real inradius = inradiusOfShell();
	int        reach    = m > 0 ? 1 : 0;
	while (m > 0 && reach + 1 <= m / 2 && (reach * beta >= M_PI / 2 || rMax >= inradius * std::sin(reach * beta)))
		reach++;

	const Real W = omega; // the walls' angular velocity (0, W, 0)

#pragma omp parallel num_threads(nt)
	{
		const int              t = threadId();
		std::vector<ForceTorque>& FT = ftBuf[t];
		auto&                     E  = eBuf[t];
		FT.assign(n, ForceTorque());
		E.fill(0);
		// 3. sphere pairs (pairForces)
		pairForces((int)((long)n * t / nt), (int)((long)n * (t + 1) / nt), periodic, period, FT, E);
#pragma omp barrier
#pragma omp master
		lap(2);
		// a sphere (body 2) against a wall (body 1) whose velocity at c is (0, W, 0) x (c - axisPoint)
		auto wallContact = [&](int i, Real overlap, const Vector3r& normal, const Vector3r& cp, const Vector3r& wallArm,
		                       int wallKind) {
			const int      sp   = large[i];
			const Vector3r arm2 = cp - sph[i].x;
			const Vector3r u1   = Vector3r(0, W, 0).cross(wallArm);
			const Vector3r u2   = sph[i].v + sph[i].w.cross(arm2);
			const Real     etaN = uniformMass ? etaNWall[sp] : schaefer::normalDamping(kn, restitution, mass[i]);
			const auto     c    = schaefer::contactForce(kn, etaN, etaT, mu, overlap, normal, u2 - u1);
			FT[i].f += c.F;
			FT[i].t += arm2.cross(c.F);
			E[2 * (3 + sp)] += etaN * c.u_n * c.u_n;
			E[2 * (3 + sp) + 1] += c.p_t;
			E[schaefer::idElastic] += 0.5 * kn * overlap * overlap;
			E[schaefer::workIndex(wallKind, sp)] += c.F.dot(u1);
			E[kCounts + 3 + 2 * (wallKind - 1) + sp] += 1;
			if (wallKind == 2) {
				E[schaefer::endDissIndex(sp)] += etaN * c.u_n * c.u_n;
				E[schaefer::endDissIndex(sp) + 1] += c.p_t;
			}
		};
		// 4. the shell: closest point of each rectangular strip
#pragma omp for schedule(static)
		for (int q = 0; q < (int)nearShell.size(); q++) {
			const int       i = nearShell[q];
			const Vector3r& x = sph[i].x;
			const Real      r = rad[i];
			const Real      rim = inradius - r; // nearer the axis than this: no strip in reach
			if (x[0] * x[0] + x[2] * x[2] < rim * rim && rim > 0) continue;
			const Vector2r p2(x[0], x[2]);
			// the sphere's sector k0: between the rays through vertices k0 and k0 + 1 (mod m), decided
			// by which side of each ray the centre lies on, so it is a function of the position and
			// the polygon alone (the same wherever the search starts: bit-exact resume); the search
			// starts from the sector of the last step (it moves by at most one in a step), from
			// atan2 after a list build
			auto left = [&](int k) { return vert[k][0] * p2[1] - vert[k][1] * p2[0] >= 0; }; // of ray k
			int  k0   = shellSector[q];
			if (k0 < 0) {
				Real alpha = std::atan2(x[2], x[0]) - angle;
				alpha -= 2 * M_PI * std::floor(alpha / (2 * M_PI));
				k0 = std::min(m - 1, (int)std::floor(alpha / beta));
			}
			for (int walk = 0; walk < m && !left(k0); walk++)
				k0 = k0 == 0 ? m - 1 : k0 - 1;
			for (int walk = 0; walk < m && left(k0 + 1 == m ? 0 : k0 + 1); walk++)
				k0 = k0 + 1 == m ? 0 : k0 + 1;
			shellSector[q] = k0;
			bool touched = false;
			for (int dk = -reach; dk <= reach; dk++) {
				int k = k0 + dk;
				if (k < 0) k += m;
				else if (k >= m) k -= m;
				// a contact with the point of strip k at (along the strip sAlong, axial yAt) when nearer than r
				auto touch = [&](Real sAlong, Real yAt) {
					const Vector2r q2 = vert[k] + sAlong * tang[k];
					const Vector3r d  = x - Vector3r(q2[0], yAt, q2[1]);
					const Real     d2 = d.squaredNorm();
					if (!(d2 < r * r)) return;
					const Real     dist    = std::sqrt(d2);
					const Vector3r normal  = dist > 0 ? Vector3r(d / dist) : Vector3r(-tang[k][1], 0, tang[k][0]);
					const Real     overlap = r - dist;
					const Vector3r cp      = x - (r - 0.5 * overlap) * normal;
					wallContact(i, overlap, normal, cp, cp, 1);
					touched = true;
				};
				const Real s = (p2 - vert[k]).dot(tang[k]);
				if (facetTriangles) { // YADE's facets: each triangle of the strip its own contact
					const Real dy  = 2 * halfLength / axialRings;
					const int  jLo = std::max(0, (int)std::floor((x[1] - r + halfLength) / dy));
					const int  jHi = std::min(axialRings - 1, (int)std::floor((x[1] + r + halfLength) / dy));
					for (int j = jLo; j <= jHi; j++) {
						const Real y0 = -halfLength + j * dy, y1 = j + 1 == axialRings ? halfLength : -halfLength + (j + 1) * dy;
						// in (s, y): (a_k, a_k+1, b_k+1) and (a_k, b_k+1, b_k)
						const Vector2r c1 = closestOnTriangle(Vector2r(s, x[1]), Vector2r(0, y0), Vector2r(side, y0), Vector2r(side, y1));
						const Vector2r c2 = closestOnTriangle(Vector2r(s, x[1]), Vector2r(0, y0), Vector2r(side, y1), Vector2r(0, y1));
						touch(c1[0], c1[1]);
						touch(c2[0], c2[1]);
					}
					continue;
				}
				if (s <= 0) { // closest point is this strip's first edge: owned by the previous strip if it ends there too
					const int kp = k == 0 ? m - 1 : k - 1;
					if ((p2 - vert[kp]).dot(tang[kp]) >= side) continue;
				}
				touch(std::min(side, std::max(Real(0), s)), endWalls ? std::min(halfLength, std::max(-halfLength, x[1])) : x[1]);
			}
			if (touched) E[kOnWalls + large[i]] += 1;
		}
#pragma omp barrier
#pragma omp master
		lap(3);
		// 5. end walls (YADE Wall geometry)
#pragma omp for schedule(static)
		for (int q = 0; q < (int)nearEnd.size(); q++) {
			const int       i       = nearEnd[q];
			const Vector3r& x       = sph[i].x;
			bool            touched = false;
			for (int w = 0; w < 2; w++) {
				const Real yw   = w == 0 ? -halfLength : halfLength;
				const Real dist = x[1] - yw;
				if (!(std::abs(dist) < rad[i])) continue;
				Vector3r normal(0, dist > 0 ? 1. : -1., 0);
				Vector3r cp = x;
				cp[1]       = yw;
				const Vector3r wallPos(0, yw, 0);
				wallContact(i, -(std::abs(dist) - rad[i]), normal, cp, cp - wallPos, 2);
				touched = true;
			}
			if (touched) E[kOnWalls + 2 + large[i]] += 1;
		}
		// 6. thread buffers summed in thread order; one addForce/addTorque per sphere, or the
		// leapfrog update of the sphere (integrate)
#pragma omp barrier
#pragma omp master
		lap(4);
		const Real dt = scene->dt;
		// the bodies get the state on the last step of O.run(n) (and at every O.step()), when
		// Python may look at them next
		const bool sync = scene->iter + 1 >= scene->stopAtIter;
#pragma omp for schedule(static)
		for (int i = 0; i < n; i++) {
			Vector3r f = ftBuf[0][i].f, tq = ftBuf[0][i].t;
			for (int k = 1; k < nt; k++) {
				f += ftBuf[k][i].f;
				tq += ftBuf[k][i].t;
			}
			if (integrate) {
				SphereState& p = sph[i];
				p.v += dt * (f / mass[i] + gravity);
				p.x += p.v * dt;
				p.w += dt * tq.cwiseQuotient(inertia[i]);
				if (sync) putState(i);
			} else {
				if (f != Vector3r::Zero()) scene->forces.addForce(ids[i], f);
				if (tq != Vector3r::Zero()) scene->forces.addTorque(ids[i], tq);
			}
		}
	}

	lap(5);
	std::array<Real, 32> sum = eBuf[0];
	for (int k = 1; k < nt; k++)
		for (int a = 0; a < 32; a++)
			sum[a] += eBuf[k][a];
	for (int a = 0; a < 7; a++)
		contactCounts[a] = (int)sum[kCounts + a];
	for (int a = 0; a < 4; a++)
		spheresOnWalls[a] = (int)sum[kOnWalls + a];
	if (bookEnergies || scene->trackEnergy) {
		EnergyTracker& tracker = *scene->energy;
		if (energy.tracker != &tracker || energy.size != tracker.names.size()) energy.refresh(tracker);
		const Real dt = scene->dt;
		for (int a = 0; a < schaefer::nEnergies; a++) {
			if (a == schaefer::idElastic) tracker.energies.set(energy.ids[a], sum[a]);
			else tracker.energies.add(energy.ids[a], sum[a] * dt);
		}
	}
	lap(6);
	if (omega != 0) rotationSteps++;
	turnBodies();
}

void DrumContactEngine::turnBodies()
{
	if (turnedBodies.empty()) return;
	if (turnedPos.size() != turnedBodies.size()) { // first sight: the bodies as they are now
		turnedPos.clear();
		turnedOri.clear();
		for (int id : turnedBodies) {
			const State& s = *Body::byId(id, scene)->state;
			turnedPos.push_back(s.pos);
			turnedOri.push_back(s.ori);
		}
		turnedFrom = rotationSteps - (omega != 0 ? 1 : 0); // they were seen before this step's turn
	}
	const Quaternionr q(AngleAxisr(omega * scene->dt * (Real)(rotationSteps - turnedFrom), Vector3r::UnitY()));
	for (size_t k = 0; k < turnedBodies.size(); k++) {
		State& s = *Body::byId(turnedBodies[k], scene)->state;
		s.pos    = q * turnedPos[k];
		s.ori    = q * turnedOri[k];
	}
}

} // namespace yade
