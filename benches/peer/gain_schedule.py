"""The alternative to the full law's online design (issue 13): a gain schedule over the
configuration. The fast subsystem at e = 0 depends on theta2, theta3 (and the payload); this
script designs the full law's gain (exact ZOH by scipy's expm, the minimum-energy gain by
scipy's discrete Lyapunov solver: a third road, independent of flebot's) on square grids over
the working region of experiments/flebot2-trials.toml, interpolates it bilinearly at random
points, and reports the worst relative gain error and the worst |z| of the loop closed with
the interpolated gain (designed: 0.9). It also reports how much the gain changes with the
payload (0.3 -> 0.8 kg), the axis a schedule would need once the payload is learnt.

    pip install numpy scipy
    cargo build --release && python3 benches/peer/gain_schedule.py
"""
import json, subprocess, numpy as np, scipy.linalg as sl, itertools
import os
EXE=os.environ.get("FLEBOT", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "target", "release", "flebot"))
Ts=1/128; rho=0.9**0.5; Om=np.array([2.86,2.86,2.52])  # FLEBOT II's Ts and drivers' Omega (models/flebot2.toml)
def terms(th, mp=0.3):
    d=json.loads(subprocess.check_output([EXE,"eval","--theta",",".join(map(str,th)),"--param",f"mp={mp}","--json"]))
    return np.array(d["M22"]),np.array(d["K22"]),np.array(d["M21"])
def zoh(M22,K22,M21):
    nf=4;nr=3
    A=np.block([[np.zeros((nf,nf)),np.eye(nf)],[-np.linalg.solve(M22,K22),np.zeros((nf,nf))]])
    B=np.vstack([np.zeros((nf,nr)),-np.linalg.solve(M22,M21)])
    E=sl.expm(np.block([[A,B],[np.zeros((nr,2*nf+nr))]])*Ts); return E[:8,:8],E[:8,8:]
def gain(Ad,Bd):
    F=np.linalg.inv(Ad/rho); B=Bd/rho; R=np.diag(Om**2)
    G=F@B@np.linalg.inv(R)@B.T@F.T
    X=sl.solve_discrete_lyapunov(F,G)
    P=np.linalg.inv(X); return np.linalg.solve(R+B.T@P@B, B.T@P@(Ad/rho))
def at(th2,th3,mp=0.3):
    M22,K22,M21=terms((0.0,th2,th3),mp); Ad,Bd=zoh(M22,K22,M21); return Ad,Bd,gain(Ad,Bd)
for n in [4,8,16]:
    t2=np.linspace(0.9,1.45,n+1); t3=np.linspace(-1.5,-0.5,n+1)
    grid={}
    worst_k=0; worst_z=0
    # test at cell centres of a few cells
    rng=np.random.default_rng(1)
    for _ in range(12):
        i=rng.integers(n); j=rng.integers(n); u=rng.random(); v=rng.random()
        for (a,b) in [(i,j),(i+1,j),(i,j+1),(i+1,j+1)]:
            if (a,b) not in grid: grid[(a,b)]=at(t2[a],t3[b])[2]
        K=(1-u)*(1-v)*grid[(i,j)]+u*(1-v)*grid[(i+1,j)]+(1-u)*v*grid[(i,j+1)]+u*v*grid[(i+1,j+1)]
        Ad,Bd,Kx=at(t2[i]+u*(t2[i+1]-t2[i]), t3[j]+v*(t3[j+1]-t3[j]))
        worst_k=max(worst_k, np.abs(K-Kx).max()/np.abs(Kx).max())
        worst_z=max(worst_z, np.abs(np.linalg.eigvals(Ad-Bd@K)).max())
    print(f"grid {n+1}x{n+1}: worst gain error {worst_k:.2e}, worst |z| {worst_z:.5f}")
# payload dependence
_,_,K3=at(1.2,-1.0,0.3); _,_,K8=at(1.2,-1.0,0.8); print("gain change 0.3->0.8 kg:", np.abs(K8-K3).max()/np.abs(K3).max())
